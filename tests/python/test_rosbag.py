"""ROS bags in and out: a bag written by another program gives the folder's poses; bad input is one line."""
from __future__ import annotations

import json
import os

import numpy as np
import pytest

pytest.importorskip("rosbags")

import linktrack  # noqa: E402
from linktrack import cli, synth  # noqa: E402
from linktrack.rosbag_source import BagSource, image_to_rgb  # noqa: E402

import seq_to_bag  # noqa: E402  (tests/python is on the path: pytest's rootdir-relative import)

TOPICS = dict(image="/camera/image_raw", info="/camera/camera_info")


@pytest.fixture(scope="module")
def seq(tmp_path_factory) -> str:
    out = str(tmp_path_factory.mktemp("rosbag") / "seq")
    synth.generate(out, frames=6, width=200, height=150, seed=5, progress=False, cone_motion=True)
    return out


def _init_json(seq, path):
    s = linktrack.Sequence.open(seq)
    with open(path, "w") as f:
        json.dump({k: v.tolist() for k, v in s.initial_poses.items()}, f)
    return str(path)


def _track_bag_cli(bag, seq, out, capsys, *extra, image_topic=TOPICS["image"], world="world",
                   camera="camera_optical"):
    init = _init_json(seq, os.path.join(os.path.dirname(out), "init.json"))
    argv = ["track", str(bag), "--image-topic", image_topic, "--camera-info-topic", TOPICS["info"],
            "--world-frame", world, "--camera-frame", camera, "--arm", os.path.join(seq, "arm", "arm.json"),
            "--initial-poses", init, "--out", str(out), "--quiet", *extra]
    rc = cli.main(argv)
    o = capsys.readouterr()
    return rc, o.out, o.err


def _poses(out_dir, seq):
    s = linktrack.Sequence.open(seq)
    return {n: np.array([T for _, T in sorted(linktrack.read_tum(os.path.join(out_dir, f"{n}.txt"), s.fps).items())])
            for n in s.arm.link_names}


@pytest.mark.parametrize("storage", ["mcap", "sqlite3", "ros1"])
def test_a_bag_of_a_sequence_gives_the_folders_poses(seq, tmp_path, capsys, storage):
    bag = str(tmp_path / ("run.bag" if storage == "ros1" else "run"))
    seq_to_bag.convert(seq, bag, storage=storage, ros1=storage == "ros1")
    rc, out, err = _track_bag_cli(bag, seq, tmp_path / "out_bag", capsys)
    assert rc == 0, err
    assert "tracked 6 frames" in out
    linktrack.track_sequence(seq, out_dir=str(tmp_path / "out_dir"))
    a, b = _poses(str(tmp_path / "out_bag"), seq), _poses(str(tmp_path / "out_dir"), seq)
    for name in a:
        assert a[name].shape == (6, 4, 4)
        # The camera pose reaches the tracker through tf (world -> rig -> camera_link -> camera_optical),
        # equal to the folder's to the last bits or so; the poses written are the same.
        assert np.array_equal(a[name], b[name]), (name, np.abs(a[name] - b[name]).max())
        assert open(tmp_path / "out_bag" / f"{name}.txt").read() == open(tmp_path / "out_dir" / f"{name}.txt").read()
    sa = open(tmp_path / "out_bag" / "status.csv").read()
    sb = open(tmp_path / "out_dir" / "status.csv").read()
    assert [l.split(",")[:3] for l in sa.splitlines()] == [l.split(",")[:3] for l in sb.splitlines()]


def test_the_optical_frame_is_the_opencv_camera_frame(seq, tmp_path):
    """T_world_camera_optical from the bag's tf is the sequence's T_world_camera (OpenCV: x right, y down,
    z forward), although the mount between rig and optical frame goes through ROS's camera_link (x forward)."""
    bag = str(tmp_path / "run")
    seq_to_bag.convert(seq, bag)
    s = linktrack.Sequence.open(seq)
    with BagSource(bag, TOPICS["image"], TOPICS["info"], "world", "camera_optical") as src:
        assert src.fps == s.fps and src.frames == s.frames
        assert np.allclose(src.camera.K, s.camera.K) and (src.camera.width, src.camera.height) == (200, 150)
        frames = list(src)
        link_T = src.tf.lookup("world", "camera_link", frames[0][4])
    for i, image, problem, T, stamp in frames:
        assert problem is None
        assert np.allclose(T, s.camera_poses[i], atol=1e-12)
        assert np.array_equal(image, s.image(i))  # raw images arrive unchanged
        assert stamp == seq_to_bag.START_NS + round(i * 1e9 / s.fps)
    # camera_link's x axis (ROS body forward) is the optical z axis; its y (left) is optical -x.
    T0 = s.camera_poses[0]
    assert np.allclose(link_T[:3, 0], T0[:3, 2], atol=1e-12)
    assert np.allclose(link_T[:3, 1], -T0[:3, 0], atol=1e-12)
    # A point ahead on the optical z axis projects to the principal point.
    p_world = T0 @ np.array([0, 0, 0.5, 1.0])
    p_cam = np.linalg.inv(frames[0][3]) @ p_world
    assert np.allclose(s.camera.project(p_cam[None, :3])[0], [s.camera.K[0, 2], s.camera.K[1, 2]], atol=1e-6)


def test_images_between_tf_messages_are_interpolated_and_without_tf_are_bad_frames(seq, tmp_path, capsys):
    bag = str(tmp_path / "run")
    seq_to_bag.convert(seq, bag, tf_from_frame=2)
    s = linktrack.Sequence.open(seq)
    with BagSource(bag, TOPICS["image"], TOPICS["info"], "world", "camera_optical") as src:
        frames = list(src)
        # Half-way between frames 3 and 4: the converter's own half-way pose, found by interpolation.
        mid = (frames[3][4] + frames[4][4]) // 2
        T_mid = src.tf.lookup("world", "camera_optical", mid)
    assert [f[1] is None for f in frames] == [True, True, False, False, False, False]
    assert "no T_world_camera" in frames[0][2] and "outside its messages" in frames[0][2]
    expected = seq_to_bag._halfway(s.camera_poses[3], s.camera_poses[4])
    assert np.allclose(T_mid, expected, atol=1e-6)
    rc, out, err = _track_bag_cli(bag, seq, tmp_path / "out", capsys)
    assert rc == 0, err
    assert "frame 0: no T_world_camera" in out and "frame 1: no T_world_camera" in out


@pytest.mark.parametrize("encoding", ["bgr8", "mono8"])
def test_bgr_and_mono_images_are_given_as_rgb(seq, tmp_path, encoding):
    bag = str(tmp_path / "run")
    seq_to_bag.convert(seq, bag, encoding=encoding)
    s = linktrack.Sequence.open(seq)
    with BagSource(bag, TOPICS["image"], TOPICS["info"], "world", "camera_optical") as src:
        _, image, _, _, _ = next(iter(src))
    rgb = s.image(0)
    assert np.array_equal(image, rgb if encoding == "bgr8" else np.repeat(rgb[:, :, :1], 3, axis=2))


def test_compressed_images(seq, tmp_path, capsys):
    bag = str(tmp_path / "run")
    topics = seq_to_bag.convert(seq, bag, compressed=True)
    rc, out, err = _track_bag_cli(bag, seq, tmp_path / "out", capsys, image_topic=topics["image"])
    assert rc == 0, err
    linktrack.track_sequence(seq, out_dir=str(tmp_path / "out_dir"))
    a, b = _poses(str(tmp_path / "out"), seq), _poses(str(tmp_path / "out_dir"), seq)
    assert all(np.array_equal(a[n], b[n]) for n in a)  # PNG is lossless


def test_padded_rows_are_cut():
    class Msg:
        height, width, encoding, step = 2, 3, "rgb8", 12
        data = np.arange(24, dtype=np.uint8)
    im = image_to_rgb(Msg, "sensor_msgs/msg/Image", "test")
    assert im.shape == (2, 3, 3) and im[1, 0, 0] == 12 and im[0, 2, 2] == 8


def _one_line_error(rc, out, err, out_dir, *needles):
    assert rc == 2
    assert len(err.strip().splitlines()) == 1, err
    for n in needles:
        assert n in err
    assert not os.path.exists(out_dir)


def test_bad_input_is_one_line_and_writes_nothing(seq, tmp_path, capsys):
    bag = str(tmp_path / "run")
    seq_to_bag.convert(seq, bag)
    out = tmp_path / "out"
    _one_line_error(*_track_bag_cli(bag, seq, out, capsys, image_topic="/cam/left"), out,
                    "no topic '/cam/left'", "/camera/image_raw")
    _one_line_error(*_track_bag_cli(bag, seq, out, capsys, world="map"), out,
                    "no tf path between 'map' and 'camera_optical'", "camera_link, camera_optical, rig, world")
    # A bag whose images have an encoding the reader does not take.
    odd = str(tmp_path / "odd")
    seq_to_bag.convert(seq, odd, encoding="yuv422")
    _one_line_error(*_track_bag_cli(odd, seq, out, capsys), out, "'yuv422' is not supported")
    # CameraInfo of another size: the sequence's camera made larger.
    big = tmp_path / "big"
    import shutil
    shutil.copytree(seq, big)
    meta = json.load(open(big / "sequence.json"))
    meta["camera"]["width"] = 320
    json.dump(meta, open(big / "sequence.json", "w"))
    seq_to_bag.convert(str(big), str(tmp_path / "bigbag"))
    _one_line_error(*_track_bag_cli(str(tmp_path / "bigbag"), seq, out, capsys, "--out-bag",
                                    str(tmp_path / "res_bag")), out, "is 320 x 150", "are 200 x 150")
    assert not os.path.exists(tmp_path / "res_bag")
    # Missing options are named.
    rc = cli.main(["track", bag, "--image-topic", TOPICS["image"], "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "--camera-info-topic" in err and "--initial-poses" in err


def test_out_bag_holds_one_tf_message_per_frame_with_every_link(seq, tmp_path, capsys):
    from rosbags.highlevel import AnyReader
    bag = str(tmp_path / "run")
    seq_to_bag.convert(seq, bag)
    res_bag = tmp_path / "result"
    rc, out, err = _track_bag_cli(bag, seq, tmp_path / "out", capsys, "--out-bag", str(res_bag))
    assert rc == 0, err
    s = linktrack.Sequence.open(seq)
    est = _poses(str(tmp_path / "out"), seq)
    with AnyReader([res_bag]) as r:
        topics = {c.topic: c for c in r.connections}
        assert topics["/tf"].msgtype == "tf2_msgs/msg/TFMessage"
        tfs = [(t, r.deserialize(raw, c.msgtype)) for c, t, raw in r.messages(connections=[topics["/tf"]])]
        images = [r.deserialize(raw, c.msgtype) for c, _, raw in r.messages(connections=[topics["/linktrack/overlay"]])]
    assert len(tfs) == s.frames and len(images) == s.frames
    for i, (t, msg) in enumerate(tfs):
        stamp = seq_to_bag.START_NS + round(i * 1e9 / s.fps)
        assert t == stamp
        assert [x.child_frame_id for x in msg.transforms] == list(s.arm.link_names)
        for x in msg.transforms:
            assert x.header.frame_id == "world"
            assert x.header.stamp.sec * 10**9 + x.header.stamp.nanosec == stamp
            T = est[x.child_frame_id][i]
            tr, q = x.transform.translation, x.transform.rotation
            assert np.allclose([tr.x, tr.y, tr.z], T[:3, 3], atol=1e-6)  # the TUM file has 6+ decimals
            R = linktrack.tf_tree.quat_to_matrix([q.x, q.y, q.z, q.w])
            assert np.allclose(R, T[:3, :3], atol=1e-5)
    assert images[0].encoding == "rgb8" and (images[0].width, images[0].height) == (200, 150)
    assert "/linktrack/joint_states" not in topics  # a cone-model arm has no joints


def test_out_bag_of_a_urdf_arm_holds_its_joint_states(tmp_path, capsys):
    from conftest import SHARED
    from pathlib import Path
    from rosbags.highlevel import AnyReader
    sample = os.path.join(SHARED, "data", "sample-iiwa")
    if not os.path.isfile(os.path.join(sample, "arm", "robot.urdf")):
        pytest.skip("../shared is absent: no URDF sample")
    bag = str(tmp_path / "run")
    seq_to_bag.convert(sample, bag, frames=3)
    res_bag = tmp_path / "result"
    argv = ["track", bag, "--image-topic", TOPICS["image"], "--camera-info-topic", TOPICS["info"],
            "--world-frame", "world", "--camera-frame", "camera_optical",
            "--arm", os.path.join(sample, "arm", "robot.urdf"),
            "--initial-poses", os.path.join(sample, "initial_link_poses.json"),
            "--out", str(tmp_path / "out"), "--out-bag", str(res_bag), "--quiet"]
    assert cli.main(argv) == 0, capsys.readouterr().err
    lines = open(tmp_path / "out" / "joints.csv").read().splitlines()
    names = lines[0].split(",")[1:]
    q = np.array([[float(x) for x in l.split(",")[1:]] for l in lines[1:]])
    with AnyReader([Path(res_bag)]) as r:
        conns = [c for c in r.connections if c.topic == "/linktrack/joint_states"]
        msgs = [r.deserialize(raw, c.msgtype) for c, _, raw in r.messages(connections=conns)]
    assert len(msgs) == 3 and names
    for i, m in enumerate(msgs):
        assert list(m.name) == names
        assert np.allclose(m.position, q[i], atol=1e-8)  # joints.csv has 9 decimals


def test_the_jpeg_sample_as_compressed_images_gives_the_folders_poses(tmp_path, capsys):
    """The sample's JPEG files sent as they are (CompressedImage): decoded here as the folder reader
    decodes them, so the poses are the same."""
    from conftest import SAMPLE
    if not os.path.isfile(os.path.join(SAMPLE, "sequence.json")):
        pytest.skip("../shared is absent: no sample")
    bag = str(tmp_path / "run")
    topics = seq_to_bag.convert(SAMPLE, bag, compressed="original", frames=4)
    argv = ["track", bag, "--image-topic", topics["image"], "--camera-info-topic", TOPICS["info"],
            "--world-frame", "world", "--camera-frame", "camera_optical",
            "--arm", os.path.join(SAMPLE, "arm", "arm.json"),
            "--initial-poses", os.path.join(SAMPLE, "initial_link_poses.json"), "--out", str(tmp_path / "out"),
            "--quiet"]
    assert cli.main(argv) == 0, capsys.readouterr().err
    linktrack.track_sequence(SAMPLE, out_dir=str(tmp_path / "ref"), frames=(0, 4))
    for n in linktrack.Sequence.open(SAMPLE).arm.link_names:
        assert open(tmp_path / "out" / f"{n}.txt").read() == open(tmp_path / "ref" / f"{n}.txt").read(), n
