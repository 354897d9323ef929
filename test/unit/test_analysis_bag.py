"""Reading bags: round trip, truncated and corrupt files, missing topics, real rosbag2 files."""

import math
from pathlib import Path

import numpy as np
import pytest

from analysis_bagfactory import first_order_run, write_bag
from sub_autopilot.analysis.bag import BagCorrupt, BagMissingTopics, BagTruncated, read_bag, scan_bag
from sub_autopilot.analysis.metrics import run_metrics
from sub_sim.units import ft_to_m

SAMPLES = Path(__file__).resolve().parents[1] / "data" / "rosbag2"  # PROVENANCE.md there
META = {"scenario": "step", "speed_kt": 20, "parameters": {"controller": {"period_s": 0.1}}, "git_revision": "deadbeef"}


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    t, psi, z, sp, s, orders = first_order_run(tau_h=30.0, tau_z=40.0)
    p = tmp_path_factory.mktemp("bags") / "step.mcap"
    write_bag(
        p,
        t,
        psi,
        z,
        sp,
        s,
        orders,
        commands=s * 1.1,
        references=np.column_stack([np.full(t.size, psi[-1]), np.full(t.size, z[-1])]),
        meta=META,
        extra_topic=True,
    )
    return p, (t, psi, z, sp, s, orders)


def test_round_trip_gives_the_written_signals_in_si(bag):
    p, (t, psi, z, sp, s, orders) = bag
    run = read_bag(p)
    assert np.allclose(run.t, t, atol=1e-9)
    assert np.allclose(run.heading, psi, atol=1e-12) and np.allclose(run.depth, z, atol=1e-12)
    assert np.allclose(run.surfaces, s, atol=1e-12)
    assert np.allclose(run.commands, 1.1 * s, atol=1e-12) and run.commands_t.size == t.size
    assert run.reference_t.size == t.size
    assert sorted((o.kind, o.t, o.value) for o in run.orders) == [
        ("depth", 0.0, pytest.approx(ft_to_m(130.0))),
        ("heading", 0.0, pytest.approx(math.radians(10))),
    ]
    assert run.meta["speed_kt"] == 20.0 and run.meta["scenario"] == "step"
    assert run.meta["parameters"] == {"controller": {"period_s": 0.1}}
    assert run.meta["git_revision"] == "deadbeef"
    assert run.meta["ignored_topics"] == ["/chatter"] and run.meta["truncated"] is False
    assert run.measurements.shape == (t.size, 3) and run.surfaces_actual.shape == (t.size, 3)
    m = run_metrics(run)
    assert m["heading_settle_s"] == pytest.approx(30 * math.log(10), abs=0.02)
    assert m["depth_settle_s"] == pytest.approx(40 * math.log(10), abs=0.02)
    assert m["max_sternplane_deg"] == pytest.approx(5.0) and m["max_rudder_deg"] == pytest.approx(3.0)


def test_truncated_bag_is_read_up_to_the_last_complete_record(bag, tmp_path):
    p, (t, *_rest) = bag
    data = p.read_bytes()
    cut = tmp_path / "killed.mcap"
    cut.write_bytes(data[: len(data) // 3])  # what SIGKILL leaves: no summary, no footer
    run = read_bag(cut)
    assert run.meta["truncated"] is True
    assert any("truncated" in w for w in run.meta["warnings"]), run.meta["warnings"]
    # A third of the bytes holds about a third of the 300 s run (4 kB chunks lose < 1 s).
    assert 60.0 < run.t[-1] < 140.0, run.t[-1]
    n = run.t.size
    assert np.allclose(run.t, t[:n]), "the data before the cut are intact"


def test_truncated_before_any_message_is_a_clear_error(bag, tmp_path):
    p, _ = bag
    cut = tmp_path / "early.mcap"
    cut.write_bytes(p.read_bytes()[:200])
    with pytest.raises(BagTruncated, match="truncated"):
        read_bag(cut)
    tiny = tmp_path / "tiny.mcap"
    tiny.write_bytes(p.read_bytes()[:5])
    with pytest.raises(BagTruncated, match="too short"):
        read_bag(tiny)


def test_corrupt_bag_is_rejected(bag, tmp_path):
    p, _ = bag
    data = bytearray(p.read_bytes())
    mid = len(data) // 2
    data[mid : mid + 64] = b"\xff" * 64  # damaged middle, intact end
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(BagCorrupt, match="damaged record"):
        read_bag(bad)
    txt = tmp_path / "notes.mcap"
    txt.write_text("this is not an MCAP file at all")
    with pytest.raises(BagCorrupt, match="not an MCAP file"):
        read_bag(txt)


def test_bag_without_surfaces_names_the_missing_topic(tmp_path):
    t, psi, z, sp, s, orders = first_order_run(t_end=20.0)
    p = write_bag(
        tmp_path / "nos.mcap",
        t,
        psi,
        z,
        sp,
        s,
        orders,
        meta=META,
        topics={"/sub/state", "/sub/orders/heading", "/sub/orders/depth"},
    )
    with pytest.raises(BagMissingTopics) as ei:
        read_bag(p)
    assert ei.value.missing == ["/sub/surfaces/actual"], ei.value.missing
    assert "/sub/state" in str(ei.value)


def test_truth_falls_back_to_measurement(tmp_path):
    t, psi, z, sp, s, orders = first_order_run(t_end=50.0)
    p = write_bag(
        tmp_path / "meas.mcap",
        t,
        psi,
        z,
        sp,
        s,
        orders,
        meta=META,
        topics={"/sub/measurement", "/sub/surfaces/actual", "/sub/orders/heading"},
    )
    run = read_bag(p)
    assert run.meta["truth_topic"] == "/sub/measurement"
    assert np.allclose(run.heading, psi, atol=1e-12)
    assert [o.kind for o in run.orders] == ["heading"]


def test_heading_is_continuous_through_180_deg(tmp_path):
    t, _, z, sp, s, _ = first_order_run(t_end=100.0)
    psi = np.radians(170 + 20 * (1 - np.exp(-t / 20)))  # 170 -> 190 deg, wraps at 180
    orders = [dict(t=0.0, kind="heading", value=math.radians(-170)), dict(t=0.0, kind="depth", value=ft_to_m(130))]
    p = write_bag(tmp_path / "wrap.mcap", t, psi, z, sp, s, orders, meta=META)
    run = read_bag(p)
    assert np.max(np.abs(np.diff(run.heading))) < 0.01
    (h,) = [o for o in run_metrics(run)["orders"] if o["kind"] == "heading"]
    assert h["change"] == pytest.approx(20.0, abs=1e-6), "-170 deg from 170 deg is +20 deg"


@pytest.mark.parametrize("name", ["only_topics.mcap", "topics_and_services.mcap"])
def test_real_rosbag2_file_says_which_topics_are_missing(name):
    p = SAMPLES / name
    bc = scan_bag(p)
    assert bc.profile == "ros2" and "/rosout" in bc.types  # read, unknown topics counted
    with pytest.raises(BagMissingTopics) as ei:
        read_bag(p)
    assert ei.value.missing == [
        "/sub/state (or /sub/measurement)",
        "/sub/surfaces/actual",
        "/sub/orders/accepted, /sub/orders/heading or /sub/orders/depth",
    ]
    assert "/parameter_events" in ei.value.present


def _cdr_encoders(types):
    from mcap_ros2._dynamic import serialize_dynamic
    from analysis_bagfactory import schema_text

    return {t: serialize_dynamic(t, schema_text(t))[t] for t in types}


def test_reads_the_project_recorders_bags_complete_and_killed(tmp_path):
    """Bags written by sub_autopilot.bagio.BagWriter (zstd chunks, rosbag2 metadata), closed and
    as a SIGKILL leaves them (file copied while the writer is still open)."""
    import shutil
    from analysis_bagfactory import _STANDARD, MSG_DIR, first_order_run
    from sub_autopilot.bagio import BagWriter, MessageDefinitions
    from sub_sim.units import wrap_angle

    extra = dict(_STANDARD)
    extra.update({f"sub_interfaces/msg/{p.stem}": p.read_text() for p in MSG_DIR.glob("*.msg")})
    defs = MessageDefinitions(prefixes=[], extra=extra)
    types = {
        "/sub/state": "sub_interfaces/msg/VehicleState",
        "/sub/surfaces/actual": "sub_interfaces/msg/SurfaceDeflections",
        "/sub/orders/heading": "sub_interfaces/msg/HeadingOrder",
        "/sub/orders/depth": "sub_interfaces/msg/DepthOrder",
    }
    enc = _cdr_encoders(set(types.values()))
    t, psi, z, sp, s, orders = first_order_run(tau_h=30.0, tau_z=40.0, t_end=200.0)
    path = tmp_path / "recorded.mcap"
    w = BagWriter(path, defs, chunk_size=16 * 1024, min_free_bytes=0)
    for topic, typ in types.items():
        w.add_topic(topic, typ)
    w.add_run_metadata("step", 20.0, {"controller": {"period_s": 0.1}})

    def hdr(ti):
        sec = int(ti)
        return {"stamp": {"sec": sec, "nanosec": int(round((ti - sec) * 1e9))}, "frame_id": "map_ned"}

    for o in orders:
        msg = {"header": hdr(o["t"]), o["kind"]: o["value"], "ramp": False, "rate": 0.0}
        w.write(f"/sub/orders/{o['kind']}", enc[types[f"/sub/orders/{o['kind']}"]](msg), 1)
    killed = tmp_path / "killed.mcap"
    for i, ti in enumerate(t):
        d = {"header": hdr(ti), "sternplane": s[i, 0], "fairwater": s[i, 1], "rudder": s[i, 2]}
        st = {
            "header": hdr(ti),
            "u": sp[i],
            "v": 0.0,
            "w": 0.0,
            "p": 0.0,
            "q": 0.0,
            "r": 0.0,
            "roll": 0.0,
            "pitch": 0.0,
            "heading": float(wrap_angle(psi[i])),
            "depth": z[i],
            "north": 0.0,
            "east": 0.0,
            "heading_unwrapped": psi[i],
            "surfaces": d,
        }
        ns = int(ti * 1e9) + 2
        w.write("/sub/state", enc[types["/sub/state"]](st), ns)
        w.write("/sub/surfaces/actual", enc[types["/sub/surfaces/actual"]](d), ns)
        if i == t.size // 2:
            w.flush()
            shutil.copy(path, killed)  # what the disk holds if the recorder dies now
    w.close()
    run = read_bag(path)
    assert run.meta["truncated"] is False and run.meta["scenario"] == "step"
    assert run.meta["parameters"] == {"controller": {"period_s": 0.1}}
    assert np.allclose(run.heading, psi) and run.t[-1] == pytest.approx(200.0)
    assert run_metrics(run)["heading_settle_s"] == pytest.approx(30 * math.log(10), abs=0.02)
    cut = read_bag(killed)
    assert cut.meta["truncated"] is True
    assert cut.t[-1] == pytest.approx(100.0, abs=0.11), cut.t[-1]
    assert cut.meta["speed_kt"] == 20.0, "the run metadata was written before the cut"


def test_rosbag2_bag_directory_with_split_files_is_read_as_one_run(bag, tmp_path):
    # `ros2 bag record` writes a directory; a split bag has several .mcap files.
    p, (t, psi, z, sp, s, orders) = bag
    d = tmp_path / "rosbag2_2026_12_13-09_00_00"
    d.mkdir()
    half = t.size // 2
    write_bag(d / "part_0.mcap", t[:half], psi[:half], z[:half], sp[:half], s[:half], orders, meta=META)
    write_bag(d / "part_1.mcap", t[half:], psi[half:], z[half:], sp[half:], s[half:], [])
    run = read_bag(d)
    assert np.allclose(run.t, t) and np.allclose(run.depth, z)
    assert run.meta["scenario"] == "step" and len(run.orders) == 2


def test_unstamped_orders_take_effect_at_the_first_step_after_reception(tmp_path):
    # Orders with stamp 0 ("at once") received before the run: effective at t = 0 even when
    # the first few truth samples share log time 0 (a recorder on sim time before /clock).
    t, psi, z, sp, s, orders = first_order_run(t_end=50.0)
    p = write_bag(tmp_path / "unstamped.mcap", t, psi, z, sp, s, orders, meta=META, clock_start_s=0.35)
    run = read_bag(p)
    assert [o.t for o in run.orders] == [0.0, 0.0]
    (h,) = [o for o in run_metrics(run)["orders"] if o["kind"] == "heading"]
    assert h["shape"] == "step" and h["change"] == pytest.approx(10.0)
