"""Writes docs/pipeline.svg: the tracker's stages per frame in the order Tracker::step calls them,
each with its source file and what it hands on (docs/architecture.md). Plain SVG, no dependency:

    python3 tools/pipeline_figure.py            # writes docs/pipeline.svg
"""
import pathlib
import sys
from xml.sax.saxutils import escape

# (stage, file, what flows to the next stage); the method's step numbers in brackets.
STAGES = [
    ("image, T_world_camera", "sequence.cpp / video / camera", "BGR image, camera pose"),
    ("prediction [4]", "prediction.cpp", "predicted T_world_link (or joints q)"),
    ("edges + distance transform [11]", "edges.cpp, distance_transform.cpp", "distance, edge and direction images"),
    ("occlusion image (beside the edges)", "render.cpp", "depth + link label image"),
    ("viewpoint grid, template scoring [6-10, 12]", "viewpoints.cpp, template_engine.cpp, vk/, cpu/", "each link's best template, score, inliers"),
    ("chain fit [beyond the patent]", "chain_align.cpp, joint_align.cpp (align.cpp: links)", "link poses on the edges, joints closed"),
    ("state test [13]", "link_state.cpp", "tracked / not tracked per link"),
    ("re-acquisition", "reacquire.cpp", "guessed links found again over their joint cone"),
    ("topology filling [14]", "topology.cpp", "poses of links without evidence"),
    ("refinement [15]", "refine.cpp (NLopt)", "consistent poses, joint limits held"),
    ("states, rig suggestion [16, 5]", "tracker.cpp, rig.cpp", "TrackStep: poses, q, states, scores, timings"),
]


def svg() -> str:
    w, box_h, gap, x0, bw = 760, 46, 22, 20, 330
    h = len(STAGES) * (box_h + gap) + 20
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" '
           'font-family="sans-serif" font-size="13">',
           '<defs><marker id="a" markerWidth="8" markerHeight="8" refX="4" refY="4" orient="auto">'
           '<path d="M0,0 L8,4 L0,8 z" fill="#555"/></marker></defs>',
           f'<rect width="{w}" height="{h}" fill="white"/>']
    for i, (stage, files, flows) in enumerate(STAGES):
        y = 10 + i * (box_h + gap)
        fill = "#eef3fb" if i else "#f4f4f4"
        out.append(f'<rect x="{x0}" y="{y}" width="{bw}" height="{box_h}" rx="6" fill="{fill}" stroke="#4a6fa5"/>')
        out.append(f'<text x="{x0 + 10}" y="{y + 19}" font-weight="bold">{escape(stage)}</text>')
        out.append(f'<text x="{x0 + 10}" y="{y + 37}" fill="#444" font-size="11.5">{escape(files)}</text>')
        out.append(f'<text x="{x0 + bw + 24}" y="{y + box_h + gap / 2 + 5}" fill="#333" font-size="12">'
                   f'{escape(flows)}</text>' if i + 1 < len(STAGES) else
                   f'<text x="{x0 + bw + 24}" y="{y + 28}" fill="#333" font-size="12">{escape(flows)}</text>')
        if i + 1 < len(STAGES):
            xm = x0 + bw / 2
            out.append(f'<line x1="{xm}" y1="{y + box_h}" x2="{xm}" y2="{y + box_h + gap - 3}" stroke="#555" '
                       'marker-end="url(#a)"/>')
    out.append("</svg>")
    return "\n".join(out) + "\n"


def main() -> int:
    path = pathlib.Path(__file__).resolve().parent.parent / "docs" / "pipeline.svg"
    path.write_text(svg())
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
