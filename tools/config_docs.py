"""Writes docs/configuration.md from the tracker's key table; --check exits 1 when the committed page is stale.

    .venv/bin/python tools/config_docs.py           # regenerate
    .venv/bin/python tools/config_docs.py --check   # what tests/python/test_config_docs.py checks
"""
import argparse
import pathlib
import sys

from linktrack import config_docs

PAGE = pathlib.Path(__file__).resolve().parent.parent / "docs" / "configuration.md"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="compare with the committed page instead of writing it")
    ap.add_argument("--page", type=pathlib.Path, default=PAGE, help="the page (default: docs/configuration.md)")
    args = ap.parse_args()
    page, text = args.page, config_docs.markdown()
    if args.check:
        if not page.exists() or page.read_text() != text:
            print(f"{page} is stale: run python tools/config_docs.py", file=sys.stderr)
            return 1
        return 0
    page.write_text(text)
    print(f"wrote {page}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
