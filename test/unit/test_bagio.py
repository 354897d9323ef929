"""sub_autopilot.bagio without ROS: rosbag2 layout, crash tolerance, start-up errors.

The message definitions come from the installed packages' ``share/<pkg>/msg`` (the venv
holds the ROS 2 wheels' ``share/``, ``install/sub_interfaces`` the project's), or, when
those are missing, from ``sub_interfaces/msg`` in the source tree plus small texts given
here, so the file layout is tested either way.  CDR payloads are built by hand.
"""

from __future__ import annotations

import os
import struct
import sys
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader, NonSeekingReader
from mcap.exceptions import McapError

from sub_autopilot import bagio

REPO = Path(__file__).resolve().parents[2]
SAMPLES = REPO / 'test' / 'data' / 'rosbag2'  # real rosbag2 files (PROVENANCE.md there)

HEADER_MSG = 'builtin_interfaces/Time stamp\nstring frame_id\n'
TIME_MSG = 'int32 sec\nuint32 nanosec\n'


def _definitions():
    prefixes = [REPO / 'install' / 'sub_interfaces', Path(sys.prefix)]
    extra = {}
    if not (Path(sys.prefix) / 'share' / 'std_msgs' / 'msg' / 'Header.msg').is_file():
        extra['std_msgs/msg/Header'] = HEADER_MSG
        extra['builtin_interfaces/msg/Time'] = TIME_MSG
    if not (REPO / 'install' / 'sub_interfaces' / 'share' / 'sub_interfaces' / 'msg').is_dir():
        for f in (REPO / 'sub_interfaces' / 'msg').glob('*.msg'):
            extra[f'sub_interfaces/msg/{f.stem}'] = f.read_text()
    return bagio.MessageDefinitions(prefixes=prefixes, extra=extra)


def cdr_measurement(sec: int, heading: float, depth: float = 30.0, speed: float = 10.0) -> bytes:
    """CDR (little endian) of sub_interfaces/msg/Measurement with an empty frame_id."""
    body = struct.pack('<iI', sec, 0) + struct.pack('<I', 1) + b'\0'
    body += b'\0' * (-(len(body)) % 8)  # align the float64s (offsets from the body start)
    body += struct.pack('<ddd', heading, depth, speed)
    return b'\x00\x01\x00\x00' + body


def write_bag(path: Path, n: int = 50, **kw) -> bagio.BagWriter:
    w = bagio.BagWriter(path, _definitions(), min_free_bytes=0, **kw)
    w.add_run_metadata('step', 20.0, {'controller': {'period_s': 0.1}}, git_revision='deadbeef')
    w.add_topic('/sub/measurement', 'sub_interfaces/msg/Measurement', [bagio.qos_profile(depth=100)])
    w.add_topic(
        '/sub/orders/heading',
        'sub_interfaces/msg/HeadingOrder',
        [bagio.qos_profile(depth=1, durability='transient_local')],
    )
    for i in range(n):
        w.write(
            '/sub/measurement',
            cdr_measurement(i, 0.01 * i),
            1_000_000_000 + i * 10_000_000,
            999_000_000 + i * 10_000_000,
        )
    return w


def measurement_log_times(path):
    """Log times of the /sub/measurement messages on disk (write_bag also writes the run
    description, one /sub/run_info message at the first message's time)."""
    return [m.message.log_time for m in bagio.iter_messages(path) if m.topic == '/sub/measurement']


def summary_of(path):
    with open(path, 'rb') as f:
        r = make_reader(f)
        return r.get_header(), r.get_summary(), list(r.iter_metadata())


# --------------------------------------------------------------------------- schemas
def test_schema_text_lists_nested_types_depth_first_once_like_rosbag2():
    defs = _definitions()
    text = defs.schema_text('sub_interfaces/msg/VehicleState')
    sections = [line for line in text.splitlines() if line.startswith('MSG: ')]
    # VehicleState: Header (-> Time) first, then SurfaceDeflections, whose Header is not repeated.
    assert sections == [
        'MSG: std_msgs/Header',
        'MSG: builtin_interfaces/Time',
        'MSG: sub_interfaces/SurfaceDeflections',
    ], sections
    assert ('\n' + '=' * 80 + '\nMSG: std_msgs/Header\n') in text
    assert text.startswith(defs.msg_text('sub_interfaces/msg/VehicleState'))


def test_schema_sections_follow_the_real_rosbag2_sample_format():
    if not (Path(sys.prefix) / 'share' / 'rcl_interfaces' / 'msg' / 'ParameterEvent.msg').is_file():
        pytest.skip('rcl_interfaces .msg files not installed in this environment')
    with open(SAMPLES / 'only_topics.mcap', 'rb') as f:
        sample = make_reader(f).get_summary()
    ref = next(s for s in sample.schemas.values() if s.name == 'rcl_interfaces/msg/ParameterEvent')
    ours = bagio.MessageDefinitions(prefixes=[sys.prefix]).schema_text(ref.name)
    ref_sections = [l for l in ref.data.decode().splitlines() if l.startswith('MSG: ')]
    our_sections = [l for l in ours.splitlines() if l.startswith('MSG: ')]
    assert our_sections == ref_sections


def test_unknown_type_is_a_clear_error():
    with pytest.raises(bagio.DefinitionNotFound, match='nosuch_msgs/msg/Thing'):
        bagio.MessageDefinitions(prefixes=[]).schema_text('nosuch_msgs/msg/Thing')
    with pytest.raises(ValueError, match='not of the form'):
        bagio.MessageDefinitions(prefixes=[]).schema_text('Thing')


def test_qos_profile_uses_rosbag2_v9_names_and_infinite_durations():
    q = bagio.qos_profile(reliability=1, durability=2, history=1, depth=7, deadline=0, lifespan=1.5)
    assert q['reliability'] == 'reliable' and q['durability'] == 'volatile'
    assert q['history'] == 'keep_last' and q['depth'] == 7
    assert q['deadline'] == {'sec': 9223372036, 'nsec': 854775807}
    assert q['lifespan'] == {'sec': 1, 'nsec': 500_000_000}
    with pytest.raises(ValueError, match='reliability'):
        bagio.qos_profile(reliability='sometimes')


# --------------------------------------------------------------------------- layout
def test_closed_bag_has_rosbag2_layout_and_statistics(tmp_path):
    path = tmp_path / 'run.mcap'
    write_bag(path, n=50).close()
    assert bagio.is_complete(path)
    header, summary, metadata = summary_of(path)
    assert header.profile == 'ros2'
    st = summary.statistics
    # + the run description: one /sub/run_info message, its channel and schema.
    assert st.message_count == 51 and st.channel_count == 3 and st.schema_count == 3
    assert st.message_start_time == 1_000_000_000
    assert st.message_end_time == 1_000_000_000 + 49 * 10_000_000
    assert summary.chunk_indexes, 'messages must be in indexed chunks'
    for sc in summary.schemas.values():
        assert sc.encoding == 'ros2msg' and sc.name.count('/msg/') == 1
    for ch in summary.channels.values():
        assert ch.message_encoding == 'cdr'
        assert set(ch.metadata) == {'offered_qos_profiles', 'topic_type_hash'}
        profiles = yaml.safe_load(ch.metadata['offered_qos_profiles'])
        assert isinstance(profiles, list) and profiles[0]['reliability'] == 'reliable'
    names = [m.name for m in metadata]
    assert names.count('rosbag2') == 2 and names[-1] == 'rosbag2'  # like rosbag2: open + close
    assert 'sub_autopilot_run' in names


def test_rosbag2_metadata_has_the_fields_of_the_real_sample(tmp_path):
    path = tmp_path / 'run.mcap'
    write_bag(path, n=10).close()
    _, _, metadata = summary_of(path)
    ours = yaml.safe_load([m for m in metadata if m.name == 'rosbag2'][-1].metadata['serialized_metadata'])
    _, _, sample_meta = summary_of(SAMPLES / 'only_topics.mcap')
    ref = yaml.safe_load([m for m in sample_meta if m.name == 'rosbag2'][-1].metadata['serialized_metadata'])
    assert set(ours) == set(ref)
    assert ours['version'] == 9 and ours['storage_identifier'] == 'mcap'
    assert ours['message_count'] == 11  # + one /sub/run_info
    assert ours['duration']['nanoseconds'] == 9 * 10_000_000
    assert ours['starting_time']['nanoseconds_since_epoch'] == 1_000_000_000
    assert set(ours['files'][0]) == set(ref['files'][0])
    assert ours['relative_file_paths'] == ['run.mcap']
    topics = {t['topic_metadata']['name']: t for t in ours['topics_with_message_count']}
    assert set(topics['/sub/measurement']) == set(ref['topics_with_message_count'][0])
    tm = topics['/sub/measurement']['topic_metadata']
    assert set(tm) == set(ref['topics_with_message_count'][0]['topic_metadata'])
    assert topics['/sub/measurement']['message_count'] == 10
    assert topics['/sub/orders/heading']['message_count'] == 0
    assert topics['/sub/run_info']['message_count'] == 1
    assert topics['/sub/run_info']['topic_metadata']['offered_qos_profiles'][0]['durability'] == 'transient_local'
    # v9: offered_qos_profiles is a YAML sequence of maps with policy names.
    assert tm['offered_qos_profiles'][0]['history'] == 'keep_last'
    assert tm['serialization_format'] == 'cdr'


def test_run_metadata_record(tmp_path):
    path = tmp_path / 'run.mcap'
    write_bag(path, n=1).close()
    meta = bagio.read_metadata(path)[bagio.RUN_METADATA_NAME]
    assert meta['scenario'] == 'step' and float(meta['speed_kt']) == 20.0
    assert meta['git_revision'] == 'deadbeef'
    assert yaml.safe_load(meta['parameters']) == {'controller': {'period_s': 0.1}}


def test_messages_read_back_decoded_with_mcap_ros2_support(tmp_path):
    from mcap_ros2.decoder import DecoderFactory

    path = tmp_path / 'run.mcap'
    write_bag(path, n=30).close()
    with open(path, 'rb') as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        got = [
            (m.log_time, m.publish_time, m.sequence, d.header.stamp.sec, d.heading, d.depth)
            for _, _, m, d in r.iter_decoded_messages(topics=['/sub/measurement'])
        ]
    assert len(got) == 30
    for i, (log_time, pub_time, seq, sec, heading, depth) in enumerate(got):
        assert log_time == 1_000_000_000 + i * 10_000_000 and pub_time == log_time - 1_000_000
        assert seq == i + 1 and sec == i
        assert heading == pytest.approx(0.01 * i) and depth == 30.0


# --------------------------------------------------------------------------- crash safety
def test_chunk_written_within_flush_interval_even_without_new_messages(tmp_path, monkeypatch):
    now = [1000.0]
    monkeypatch.setattr(bagio.time, 'monotonic', lambda: now[0])
    path = tmp_path / 'run.mcap'
    w = write_bag(path, n=5, flush_interval_s=0.5)
    size_open = path.stat().st_size
    assert w.flush_if_due() is False  # chunk younger than 0.5 s stays in memory
    now[0] += 0.5
    assert w.flush_if_due() is True
    assert path.stat().st_size > size_open
    assert measurement_log_times(path) == [1_000_000_000 + i * 10_000_000 for i in range(5)]
    w.close()


def test_write_closes_a_chunk_once_it_is_older_than_the_interval(tmp_path, monkeypatch):
    now = [0.0]
    monkeypatch.setattr(bagio.time, 'monotonic', lambda: now[0])
    path = tmp_path / 'run.mcap'
    w = write_bag(path, n=0, flush_interval_s=0.5)
    for i in range(100):  # 100 messages over 1 s of wall time
        w.write('/sub/measurement', cdr_measurement(i, 0.0), i)
        now[0] += 0.01
    on_disk = len(measurement_log_times(path))
    # Whatever is not on disk yet arrived within the last flush interval.
    assert on_disk >= 100 - 51, on_disk
    w.close()


def test_truncated_file_reads_up_to_the_last_complete_chunk_at_every_cut(tmp_path, monkeypatch):
    now = [0.0]
    monkeypatch.setattr(bagio.time, 'monotonic', lambda: now[0])
    path = tmp_path / 'run.mcap'
    w = write_bag(path, n=0, flush_interval_s=0.5)
    for i in range(40):
        w.write('/sub/measurement', cdr_measurement(i, float(i)), i)
        now[0] += 0.1  # a chunk every 5 messages
    w.close()
    data = path.read_bytes()
    expected = list(range(40))
    previous = 0
    for cut in range(0, len(data), 7):
        part = tmp_path / 'cut.mcap'
        part.write_bytes(data[:cut])
        logs = measurement_log_times(part)
        assert logs == expected[: len(logs)], f'cut at {cut}: not a prefix'
        assert len(logs) >= previous, f'cut at {cut}: fewer messages than a shorter cut'
        previous = len(logs)
        assert not bagio.is_complete(part)
    assert previous >= 35


def test_killed_writer_file_is_recoverable_into_a_complete_bag(tmp_path):
    path = tmp_path / 'run.mcap'
    w = write_bag(path, n=20)
    w.flush()
    # Simulate SIGKILL: the process is gone, only what reached the OS is there.
    crashed = tmp_path / 'crashed.mcap'
    crashed.write_bytes(path.read_bytes())
    with pytest.raises(McapError):  # the seeking reader looks for the missing footer
        with open(crashed, 'rb') as f:
            list(make_reader(f).iter_messages())
    # The documented reading: non-seeking, in file order, stop at the end of the data.
    with open(crashed, 'rb') as f:
        got = []
        try:
            for _, _, m in NonSeekingReader(f).iter_messages(log_time_order=False):
                got.append(m.log_time)
        except McapError:
            pass
    assert len(got) == 21  # 20 measurements + the run description
    fixed = tmp_path / 'fixed.mcap'
    assert bagio.recover(crashed, fixed) == 21
    header, summary, metadata = summary_of(fixed)
    assert summary.statistics.message_count == 21 and measurement_log_times(fixed) == got[1:]
    assert bagio.read_metadata(fixed)[bagio.RUN_METADATA_NAME]['git_revision'] == 'deadbeef'
    w.close()


# --------------------------------------------------------------------------- errors at start
def test_missing_directory_is_an_error_at_start(tmp_path):
    with pytest.raises(bagio.BagWriteError, match='does not exist'):
        bagio.BagWriter(tmp_path / 'nope' / 'run.mcap', _definitions())


def test_directory_that_is_a_file_is_an_error_at_start(tmp_path):
    (tmp_path / 'file').write_text('x')
    with pytest.raises(bagio.BagWriteError):
        bagio.BagWriter(tmp_path / 'file' / 'run.mcap', _definitions())


def test_unwritable_directory_is_an_error_at_start(tmp_path):
    """A directory the recorder cannot write into fails at start, with the path in the message.

    Permission bits do not stop root (CI runs as root), so as root the directory is sysfs,
    which nobody can create files in.
    """
    if os.geteuid() == 0:
        with pytest.raises(bagio.BagWriteError, match=r'(not writable|cannot create).*'):
            bagio.BagWriter(Path('/sys') / 'sub_autopilot_probe.mcap', _definitions(), min_free_bytes=0)
        assert not (Path('/sys') / 'sub_autopilot_probe.mcap').exists()
        return
    d = tmp_path / 'ro'
    d.mkdir()
    d.chmod(0o500)
    try:
        with pytest.raises(bagio.BagWriteError, match='not writable'):
            bagio.BagWriter(d / 'run.mcap', _definitions())
    finally:
        d.chmod(0o700)


def test_full_disk_is_an_error_at_start(tmp_path):
    free = __import__('shutil').disk_usage(tmp_path).free
    with pytest.raises(bagio.BagWriteError, match='MB free'):
        bagio.BagWriter(tmp_path / 'run.mcap', _definitions(), min_free_bytes=free * 2 + 1)
    assert not (tmp_path / 'run.mcap').exists()


def test_existing_bag_is_never_overwritten(tmp_path):
    path = tmp_path / 'run.mcap'
    path.write_bytes(b'precious')
    with pytest.raises(bagio.BagWriteError, match='already exists'):
        bagio.BagWriter(path, _definitions(), min_free_bytes=0)
    assert path.read_bytes() == b'precious'


def test_write_error_during_the_run_is_reported(tmp_path):
    if not Path('/dev/full').exists():
        pytest.skip('/dev/full not available')
    w = write_bag(tmp_path / 'run.mcap', n=1)
    # The disk fills up under the open bag: its file descriptor now writes to /dev/full.
    full = os.open('/dev/full', os.O_WRONLY)
    os.dup2(full, w._file.fileno())
    os.close(full)
    with pytest.raises(bagio.BagWriteError, match='No space left'):
        w.flush()


# --------------------------------------------------------------------------- SIGKILL
_CHILD = r'''
import sys, time
sys.path.insert(0, sys.argv[1])
import test_bagio as tb
from sub_autopilot import bagio
clock = [0.0]
if sys.argv[4] == 'fake':
    bagio.time.monotonic = lambda: clock[0]   # the writer's wall clock, advanced below
dt, interval = float(sys.argv[3]), 0.5
w = tb.write_bag(__import__('pathlib').Path(sys.argv[2]), n=0, flush_interval_s=interval)
w.flush()
t0 = time.monotonic()
for k in range(10**6):
    clock[0] = k * dt
    log = k * dt if sys.argv[4] == 'fake' else time.monotonic() - t0
    print(k, int(log * 1e9), flush=True)          # announced before it is written
    w.write('/sub/measurement', tb.cdr_measurement(k, 0.0), int(log * 1e9))
    time.sleep(0.002)
'''


@pytest.mark.parametrize('clock', ['fake', 'real'])
def test_sigkill_loses_at_most_the_flush_interval(tmp_path, clock):
    """SIGKILL a process that writes a bag: what is on disk reaches to within
    flush_interval_s (0.5 s) of the last message the writer was given.

    ``fake``: the writer's clock advances 10 ms per message (2 ms real), so the bound is
    exact and asserted: loss <= interval + one message period (+ one for the message
    announced but maybe not yet handed over).  ``real``: wall-clock log times about 2 ms
    apart; the on-disk part is checked to be a prefix and the loss is printed (it also
    depends on the scheduling delay inside one write() call, so it is not asserted: no
    wall-clock race decides this test).  The process is frozen (SIGSTOP) before the kill,
    so the announced messages are final.
    """
    import signal
    import subprocess
    import select

    path = tmp_path / 'killed.mcap'
    dt = 0.010 if clock == 'fake' else 0.002
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), os.environ.get('PYTHONPATH', '')]))
    proc = subprocess.Popen(
        [sys.executable, '-c', _CHILD, str(Path(__file__).parent), str(path), str(dt), clock],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    announced = []
    # Fake clock: chunks close at messages 50, 101, 152, ... (every 51); stopping after 712
    # is the worst moment, the last message before the next chunk is due.
    stop_after = 712 if clock == 'fake' else 700
    try:
        while len(announced) < stop_after:  # > 1 s of data in both modes, several chunks
            line = proc.stdout.readline()
            assert line, proc.stderr.read()
            announced.append(int(line.split()[1]))
        proc.send_signal(signal.SIGSTOP)
        while select.select([proc.stdout], [], [], 0.2)[0]:
            line = proc.stdout.readline()
            if not line:
                break
            announced.append(int(line.split()[1]))
        proc.kill()
    finally:
        proc.kill()
        proc.wait(timeout=30)
    on_disk = measurement_log_times(path)
    assert not bagio.is_complete(path) and on_disk == announced[: len(on_disk)]
    lost_s = (announced[-1] - on_disk[-1]) * 1e-9
    print(
        f'[{clock} clock] SIGKILL after {len(announced)} messages: {len(on_disk)} on disk, '
        f'lost {len(announced) - len(on_disk)} = {lost_s:.3f} s (bound 0.5 s)'
    )
    assert len(on_disk) >= 300, 'earlier chunks must be on disk'
    if clock == 'fake':
        assert lost_s <= 0.5 + 2 * dt, lost_s


# --------------------------------------------------------------------------- bag directories
def test_bag_directory_is_written_as_rosbag2_writes_it(tmp_path):
    """`<run>/metadata.yaml` + `<run>/<run>_0.mcap`, metadata.yaml with the keys of rosbag2's
    own (test/data/rosbag2/mcap_cdr_test, version 7) plus version 9's ros_distro."""
    bag = tmp_path / 'step_20kt'
    w = write_bag(bag, n=25)
    assert w.path == bag / 'step_20kt_0.mcap' and not (bag / 'metadata.yaml').exists()
    w.close()
    assert sorted(p.name for p in bag.iterdir()) == ['metadata.yaml', 'step_20kt_0.mcap']
    assert bagio.is_complete(bag / 'step_20kt_0.mcap')
    ours = yaml.safe_load((bag / 'metadata.yaml').read_text())
    ref = yaml.safe_load((SAMPLES / 'mcap_cdr_test' / 'metadata.yaml').read_text())
    assert set(ours) == set(ref) == {'rosbag2_bagfile_information'}
    o, r = ours['rosbag2_bagfile_information'], ref['rosbag2_bagfile_information']
    assert set(o) == set(r) | {'ros_distro'}
    assert o['version'] == 9 and o['storage_identifier'] == 'mcap' and o['message_count'] == 26
    assert o['relative_file_paths'] == ['step_20kt_0.mcap'] and o['files'][0]['path'] == 'step_20kt_0.mcap'
    assert set(o['files'][0]) == set(r['files'][0])
    assert set(o['topics_with_message_count'][0]) == set(r['topics_with_message_count'][0])
    assert set(o['topics_with_message_count'][0]['topic_metadata']) == set(
        r['topics_with_message_count'][0]['topic_metadata']
    )
    # The same BagMetadata as the file's own `rosbag2` record (which has no wrapper key).
    record = bagio.read_metadata(bag / 'step_20kt_0.mcap')['rosbag2']['serialized_metadata']
    assert yaml.safe_load(record) == o
    assert o['custom_data']['scenario'] == 'step' and o['custom_data']['git_revision'] == 'deadbeef'


def test_existing_bag_directory_is_never_overwritten(tmp_path):
    (tmp_path / 'run').mkdir()
    with pytest.raises(bagio.BagWriteError, match='already exists'):
        bagio.BagWriter(tmp_path / 'run', _definitions(), min_free_bytes=0)


def _typestore_for(reader):
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg

    store = get_typestore(Stores.EMPTY)
    for c in reader.connections:
        store.register(get_types_from_msg(c.msgdef.data, c.msgtype))
    return store


@pytest.mark.parametrize('layout', ['file', 'directory'])
def test_rosbags_reads_our_bags(tmp_path, layout):
    """rosbags (an independent implementation) opens the file and the directory, finds the
    QoS profiles and definitions, and decodes every message."""
    from rosbags.rosbag2 import Reader

    bag = tmp_path / ('run.mcap' if layout == 'file' else 'run')
    write_bag(bag, n=40).close()
    with Reader(bag) as r:
        assert r.message_count == 41  # + /sub/run_info
        conns = {c.topic: c for c in r.connections}
        assert conns['/sub/measurement'].msgtype == 'sub_interfaces/msg/Measurement'
        qos = conns['/sub/orders/heading'].ext.offered_qos_profiles[0]
        assert qos.depth == 1 and qos.durability.name == 'TRANSIENT_LOCAL'
        store = _typestore_for(r)
        got = [store.deserialize_cdr(data, c.msgtype) for c, _, data in r.messages() if c.topic == '/sub/measurement']
        (info,) = [store.deserialize_cdr(data, c.msgtype) for c, _, data in r.messages() if c.topic == '/sub/run_info']
    assert [m.header.stamp.sec for m in got] == list(range(40))
    assert info.scenario == 'step' and info.git_revision == 'deadbeef'
    assert info.speed == pytest.approx(20.0 * 0.514444, rel=1e-5)  # m/s on the wire
    assert yaml.safe_load(info.parameters) == {'controller': {'period_s': 0.1}}
    assert got[7].heading == pytest.approx(0.07) and got[7].depth == 30.0


def test_rosbags_convert_round_trip_to_sqlite3_and_back(tmp_path):
    """rosbags-convert mcap -> sqlite3 -> mcap: every stage is read by bagio.scan with the
    same messages; the sqlite3 directory is read through its metadata.yaml."""
    exe = Path(sys.executable).with_name('rosbags-convert')
    src = tmp_path / 'run'
    write_bag(src, n=30).close()
    db3, back = tmp_path / 'run_db3', tmp_path / 'run_back'
    import subprocess

    for a, b, storage in ((src, db3, 'sqlite3'), (db3, back, 'mcap')):
        out = subprocess.run(
            [str(exe), '--src', str(a), '--dst', str(b), '--dst-storage', storage],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert out.returncode == 0, out.stderr
    assert any(p.suffix == '.db3' for p in db3.iterdir())
    stages = [bagio.scan(p) for p in (src, db3, back)]
    assert [s.storage for s in stages] == ['mcap', 'sqlite3', 'mcap']
    ref = [(t, m.header.stamp.sec, m.heading) for t, m in stages[0].messages['/sub/measurement']]
    assert len(ref) == 30
    for s in stages[1:]:
        assert [(t, m.header.stamp.sec, m.heading) for t, m in s.messages['/sub/measurement']] == ref
        assert s.types['/sub/measurement'] == 'sub_interfaces/msg/Measurement'


def test_real_rosbag2_bags_are_read_in_every_layout_and_storage():
    """rosbag2's own bags: an MCAP directory and the same recording in sqlite3, as directory
    and as bare storage file, give the same 7 messages."""
    results = {}
    for p in ('mcap_cdr_test', 'mcap_cdr_test/cdr_test_0.mcap', 'sqlite3_cdr_test', 'sqlite3_cdr_test/cdr_test_0.db3'):
        bc = bagio.scan(SAMPLES / p)
        results[p] = sorted((topic, t, repr(m)) for topic, items in bc.messages.items() for t, m in items)
        assert bc.counts == {'/test_topic': 3, '/array_topic': 4}, (p, bc.counts)
        assert not bc.truncated
    first = next(iter(results.values()))
    assert len(first) == 7 and all(v == first for v in results.values())
    talker = bagio.scan(SAMPLES / 'sqlite3_talker')
    assert talker.storage == 'sqlite3' and talker.counts['/topic'] == 10
    assert [m.data for _, m in talker.messages['/topic']][:2] == ['Hello, world! 0', 'Hello, world! 1']


def test_not_a_bag_is_one_clear_error(tmp_path):
    (tmp_path / 'empty').mkdir()
    with pytest.raises(bagio.BagCorrupt, match='without metadata.yaml, .mcap or .db3'):
        bagio.scan(tmp_path / 'empty')
    with pytest.raises(bagio.BagCorrupt, match='no such bag'):
        bagio.scan(tmp_path / 'nope')
    (tmp_path / 'x.db3').write_bytes(b'not sqlite')
    with pytest.raises(bagio.BagCorrupt, match='not a readable rosbag2 bag'):
        bagio.scan(tmp_path / 'x.db3')
    d = tmp_path / 'gone'
    d.mkdir()
    (d / 'metadata.yaml').write_text(
        'rosbag2_bagfile_information:\n  storage_identifier: sqlite3\n  relative_file_paths: [gone_0.db3]\n'
    )
    with pytest.raises(bagio.BagCorrupt, match='missing'):
        bagio.scan(d)
    assert issubclass(bagio.BagWriteError, bagio.BagError) and issubclass(bagio.BagWriteError, OSError)


def test_run_description_can_be_updated_and_the_last_one_counts(tmp_path):
    """E.g. the parameters the nodes report once active: a second record and a second
    /sub/run_info message; a conversion that drops records keeps the last message."""
    import subprocess
    from sub_autopilot.analysis.bag import scan_bag

    bag = tmp_path / 'run'
    w = write_bag(bag, n=5)
    w.add_run_metadata('step', 20.0, {'controller': {'period_s': 0.2}}, git_revision='cafe')
    for i in range(5, 10):
        w.write('/sub/measurement', cdr_measurement(i, 0.0), 2_000_000_000 + i)
    w.close()
    assert yaml.safe_load(bagio.read_metadata(bag)['sub_autopilot_run']['parameters']) == {
        'controller': {'period_s': 0.2}
    }
    infos = bagio.scan(bag, topics=['/sub/run_info']).messages['/sub/run_info']
    assert [m.git_revision for _, m in infos] == ['deadbeef', 'cafe']
    assert infos[1][0] == 2_000_000_005  # logged with the next message's time
    db3 = tmp_path / 'run_db3'
    exe = Path(sys.executable).with_name('rosbags-convert')
    out = subprocess.run(
        [str(exe), '--src', str(bag), '--dst', str(db3), '--dst-storage', 'sqlite3'],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    record = scan_bag(db3).metadata['sub_autopilot_run']
    assert record['git_revision'] == 'cafe' and yaml.safe_load(record['parameters']) == {
        'controller': {'period_s': 0.2}
    }


def write_split_bag(bag, n, monkeypatch):
    """A bag directory of ``n`` measurements, 0.1 s of (fake) wall time apart, split every 2
    chunks: a chunk at the latest every 0.5 s, so a file every ~12 messages.  Open: the writer."""
    now = [0.0]
    monkeypatch.setattr(bagio.time, 'monotonic', lambda: now[0])
    w = bagio.BagWriter(bag, _definitions(), min_free_bytes=0, max_chunks_per_file=2)
    w.add_run_metadata('step', 20.0, {'controller': {'period_s': 0.1}}, git_revision='deadbeef')
    w.add_topic('/sub/measurement', 'sub_interfaces/msg/Measurement', [bagio.qos_profile()])
    for i in range(n):
        w.write('/sub/measurement', cdr_measurement(i, 0.0), 1_000_000_000 + i * 10_000_000)
        now[0] += 0.1
    return w


def test_bag_directory_is_split_into_complete_files_and_read_as_one(tmp_path, monkeypatch):
    """After max_chunks_per_file chunks the next file starts, each complete and self-contained
    (schemas, channels, run description); metadata.yaml lists them with their counts; the
    readers (bagio, rosbags) see one bag; a killed recorder's directory (no metadata.yaml)
    is read in split order (_2 before _10)."""
    from rosbags.rosbag2 import Reader

    bag = tmp_path / 'long'
    write_split_bag(bag, 200, monkeypatch).close()
    files = sorted(bag.glob('*.mcap'), key=lambda f: int(f.stem.rsplit('_', 1)[1]))
    assert len(files) >= 12 and all(bagio.is_complete(f) for f in files)
    assert [f.name for f in files] == [f'long_{i}.mcap' for i in range(len(files))]
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['relative_file_paths'] == [f.name for f in files]
    assert sum(f['message_count'] for f in meta['files']) == meta['message_count']
    for f in files:  # each file stands alone: its own schemas, channels, run description
        bc = bagio.scan(f)
        assert 'sub_autopilot_run' in bc.metadata and bc.counts['/sub/run_info'] == 1, f
    whole = bagio.scan(bag)
    assert [m.header.stamp.sec for _, m in whole.messages['/sub/measurement']] == list(range(200))
    with Reader(bag) as r:
        assert sum(1 for c, _, _ in r.messages() if c.topic == '/sub/measurement') == 200
    (bag / 'metadata.yaml').unlink()  # as a killed recorder leaves it
    assert [m.header.stamp.sec for _, m in bagio.scan(bag).messages['/sub/measurement']] == list(range(200))


def test_unclosed_split_bag_is_repaired_complete_and_its_files_kept(tmp_path, monkeypatch):
    """A recorder that died mid-file leaves complete earlier files, a last file without summary
    or footer and no metadata.yaml: repair_bag rewrites every readable message (in order; each
    channel and the run record once) as a complete bag, and keeps the files as they were."""
    from rosbags.rosbag2 import Reader

    bag = tmp_path / 'run'
    w = write_split_bag(bag, 60, monkeypatch)
    w.flush()
    # SIGKILL now: what reached the OS stays; the writer never closes (no summary, no metadata.yaml).
    files = sorted(bag.glob('*.mcap'), key=lambda f: int(f.stem.rsplit('_', 1)[1]))
    assert len(files) >= 3 and not bagio.is_complete(files[-1]) and all(bagio.is_complete(f) for f in files[:-1])
    before = {f.name: f.read_bytes() for f in files}
    readable = [m.header.stamp.sec for _, m in bagio.scan(bag).messages['/sub/measurement']]
    assert readable == list(range(60))
    assert not bagio.bag_is_complete(bag)
    keep = tmp_path / 'logs' / 'unclosed'
    n = bagio.repair_bag(bag, keep)
    assert bagio.bag_is_complete(bag)
    assert {f.name: f.read_bytes() for f in (keep / 'run').glob('*.mcap')} == before  # kept as they were
    whole = bagio.scan(bag)
    assert [m.header.stamp.sec for _, m in whole.messages['/sub/measurement']] == readable
    assert whole.counts == bagio.scan(keep / 'run').counts and n == sum(whole.counts.values())
    assert bagio.read_metadata(bagio.bag_files(bag)[1][0])[bagio.RUN_METADATA_NAME]['git_revision'] == 'deadbeef'
    with Reader(bag) as r:  # what `ros2 bag info` reads: metadata.yaml and complete files
        assert sum(1 for c, _, _ in r.messages() if c.topic == '/sub/measurement') == 60
    assert bagio.repair_bag(bag, keep) is None  # complete: nothing to do
    w.close()


def test_sigint_in_the_middle_of_a_chunk_leaves_the_writer_whole(tmp_path, monkeypatch):
    """SIGINT arrives while the mcap Writer compresses a chunk (rclpy's handler ends in
    KeyboardInterrupt wherever the main thread is): it is delivered after the call, so
    close() still writes a file whose index finds every message."""
    import signal
    import threading

    import zstandard

    path = tmp_path / 'run.mcap'
    w = write_bag(path, n=10)
    real = zstandard.compress
    main = threading.main_thread().ident

    def interrupted(data, *a, **kw):
        signal.pthread_kill(main, signal.SIGINT)  # pending: the Python handler runs at the next chance
        return real(data, *a, **kw)

    monkeypatch.setattr(zstandard, 'compress', interrupted)
    # Python's own SIGINT handler, whatever this process inherited: a pytest worker started in
    # the background of a non-interactive shell has SIGINT ignored (seen: DID NOT RAISE).
    inherited = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        with pytest.raises(KeyboardInterrupt):
            w.flush()
    finally:
        signal.signal(signal.SIGINT, inherited)
    monkeypatch.setattr(zstandard, 'compress', real)
    for i in range(10, 15):
        w.write('/sub/measurement', cdr_measurement(i, 0.0), 2_000_000_000 + i)
    w.close()
    with open(path, 'rb') as f:
        secs = [m.log_time for _, _, m in make_reader(f).iter_messages(topics=['/sub/measurement'])]
    assert len(secs) == 15


def test_a_recorded_run_info_is_not_duplicated_and_is_repeated_in_every_split_file(tmp_path, monkeypatch):
    """The recorder writes the graph's own /sub/run_info (add_run_metadata(message=False)): the
    writer adds none of its own, and each file of a split bag starts with a copy of the last one."""
    now = [0.0]
    monkeypatch.setattr(bagio.time, 'monotonic', lambda: now[0])
    defs = _definitions()
    bag = tmp_path / 'graph'
    w = bagio.BagWriter(bag, defs, min_free_bytes=0, max_chunks_per_file=2)
    w.add_run_metadata('step', 20.0, {'controller': {'safe_state': 'neutral'}}, 'rev', message=False)
    w.add_topic('/sub/measurement', 'sub_interfaces/msg/Measurement', [bagio.qos_profile()])
    w.add_topic(bagio.RUN_INFO_TOPIC, bagio.RUN_INFO_TYPE, [bagio.RUN_INFO_QOS])
    first = bagio.run_info_cdr(defs, 'step', 20.0, 'controller: {safe_state: neutral}\n', 'rev')
    w.write(bagio.RUN_INFO_TOPIC, first, 1_000_000_000)
    later = bagio.run_info_cdr(defs, 'step', 20.0, 'controller: {safe_state: hold}\n', 'rev')
    for i in range(100):
        if i == 50:  # a new description (the parameter dump), again written by the caller
            w.add_run_metadata('step', 20.0, {'controller': {'safe_state': 'hold'}}, 'rev', message=False)
            w.write(bagio.RUN_INFO_TOPIC, later, 1_000_000_000 + i * 10_000_000)
        w.write('/sub/measurement', cdr_measurement(i, 0.0), 1_000_000_000 + i * 10_000_000)
        now[0] += 0.1
    w.close()
    files = sorted(bag.glob('*.mcap'), key=lambda f: int(f.stem.rsplit('_', 1)[1]))
    assert len(files) >= 6
    per_file = [bagio.scan(f, {bagio.RUN_INFO_TOPIC}).messages.get(bagio.RUN_INFO_TOPIC, []) for f in files]
    # the file holding the change has its copy and the new one; every other file exactly one
    assert sorted(len(m) for m in per_file)[:-1] == [1] * (len(files) - 1) and max(len(m) for m in per_file) <= 2
    assert per_file[0][0][1].parameters.endswith('neutral}\n') and per_file[-1][-1][1].parameters.endswith('hold}\n')
    whole = bagio.scan(bag, {bagio.RUN_INFO_TOPIC})
    assert len(whole.messages[bagio.RUN_INFO_TOPIC]) == len(files) + 1  # the copies + the change
