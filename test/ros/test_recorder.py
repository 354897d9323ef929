"""The installed recorder_node over DDS: what it writes, how it stops, how it fails.

Each test starts ``install/sub_autopilot/lib/sub_autopilot/recorder_node`` as its own
process, publishes from a test node in this process, and reads the bag back with
mcap / mcap-ros2-support, comparing its structure with the real rosbag2 files in
``shared/rosbag2-samples``.
"""

from __future__ import annotations

import signal
import time
from pathlib import Path

import pytest
import yaml
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, make_reader
from mcap_ros2.decoder import DecoderFactory

from sub_autopilot import bagio

pytest.importorskip('sub_interfaces.msg', reason='sub_interfaces not built: run scripts/setup.sh')
from sub_interfaces.msg import HeadingOrder, Measurement  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
SAMPLES = REPO / 'test' / 'data' / 'rosbag2'  # real rosbag2 files (PROVENANCE.md there)

RECORDED = ['/sub/measurement', '/sub/orders/heading']


def _diag_count(diags, topic=None):
    """Latest message count reported by the recorder on /diagnostics."""
    return _diag_int(diags, 'messages' if topic is None else f'count {topic}')


def _diag_int(diags, key):
    """Latest value of ``key`` in the recorder's /diagnostics status (0 before any)."""
    for arr in reversed(diags):
        for st in arr.status:
            if st.name == 'recorder':
                values = {kv.key: kv.value for kv in st.values}
                return int(values.get(key, 0))
    return 0


def _start_recorder(ros_process, bag: Path, **params):
    p = {
        'bag_path': str(bag) if bag is not None else '',
        'topics': RECORDED,
        'scenario': 'unit',
        'speed_kt': 20.0,
        'run_parameters': 'controller: {period_s: 0.1}\n',
        'git_revision': 'test-rev',
        'autostart': True,
    }  # no lifecycle manager in these tests
    p.update(params)
    return ros_process('recorder_node', params=p)


def _sample_summary(name='only_topics.mcap'):
    with open(SAMPLES / name, 'rb') as f:
        r = make_reader(f)
        return r.get_header(), r.get_summary(), list(r.iter_metadata())


def test_recorder_writes_every_message_in_rosbag2_layout(ros_process, ros_node, wait_for, tmp_path):
    node = ros_node
    # A latched order published before the recorder exists must still be recorded.
    order_pub = node.publisher('/sub/orders/heading', HeadingOrder, node.qos(depth=1, transient_local=True))
    order_pub.publish(HeadingOrder(heading=0.5, ramp=True, rate=0.01))
    # The publisher's history must hold the burst: a reliable keep_last writer drops the
    # oldest unacknowledged samples when its history is full.
    meas_pub = node.publisher('/sub/measurement', Measurement, node.qos(depth=1000))
    diags = node.collect('/diagnostics', DiagnosticArray)

    bag = tmp_path / 'run.mcap'
    rec = _start_recorder(ros_process, bag, heap_trim_interval_s=0.2)
    node.wait_for_subscribers(meas_pub, proc=rec)
    n = 300
    for i in range(n):
        m = Measurement(heading=0.001 * i, depth=30.0 + i, speed=10.0)
        m.header.stamp.sec = i
        m.header.frame_id = 'map_ned'
        meas_pub.publish(m)
    wait_for(
        lambda: _diag_count(diags) >= n + 1,
        timeout=30,
        proc=rec,
        what=f'the recorder to report {n + 1} messages (last report: '
        f'{_diag_count(diags, "/sub/measurement")} measurements, '
        f'{_diag_count(diags, "/sub/orders/heading")} orders)',
    )
    # Its free native heap pages go back to the system every heap_trim_interval_s (glibc).
    from sub_autopilot import heap

    if heap.available():
        wait_for(lambda: _diag_int(diags, 'heap trims') >= 2, timeout=30, proc=rec, what='two heap trims reported')
    assert rec.stop() == 0, rec.output()
    assert 'closed' in rec.output()

    assert bagio.is_complete(bag)
    with open(bag, 'rb') as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        header, summary = r.get_header(), r.get_summary()
        decoded = [(ch.topic, m, d) for _, ch, m, d in r.iter_decoded_messages()]
        metadata = list(r.iter_metadata())
    meas = [d for t, _, d in decoded if t == '/sub/measurement']
    assert [d.header.stamp.sec for d in meas] == list(range(n)), 'lost or reordered messages'
    assert meas[7].depth == 37.0 and meas[7].header.frame_id == 'map_ned'
    orders = [d for t, _, d in decoded if t == '/sub/orders/heading']
    assert len(orders) == 1 and orders[0].heading == 0.5 and orders[0].ramp

    # Structure, compared with a file written by rosbag2 itself.
    s_header, s_summary, s_metadata = _sample_summary()
    assert header.profile == s_header.profile == 'ros2'
    # + the order + the run description the writer puts on /sub/run_info (latched QoS).
    assert summary.statistics.message_count == n + 2
    (info,) = [d for t, _, d in decoded if t == '/sub/run_info']
    assert info.scenario == 'unit' and info.git_revision == 'test-rev'
    assert yaml.safe_load(info.parameters) == {'controller': {'period_s': 0.1}}
    assert summary.statistics.channel_message_counts
    assert {sc.encoding for sc in summary.schemas.values()} == {'ros2msg'}
    assert {sc.name for sc in summary.schemas.values()} == {
        'sub_interfaces/msg/Measurement',
        'sub_interfaces/msg/HeadingOrder',
        'sub_interfaces/msg/RunInfo',
    }
    ref_channel = next(iter(s_summary.channels.values()))
    by_topic = {ch.topic: ch for ch in summary.channels.values()}
    assert set(by_topic) == set(RECORDED) | {'/sub/run_info'}
    for ch in by_topic.values():
        assert ch.message_encoding == ref_channel.message_encoding == 'cdr'
        assert set(ch.metadata) == set(ref_channel.metadata)
        assert ch.metadata['topic_type_hash'].startswith('RIHS01_')
    offered = yaml.safe_load(by_topic['/sub/measurement'].metadata['offered_qos_profiles'])
    # As in rosbag2's own files, DDS discovery does not carry history/depth (depth 0).
    assert offered[0]['reliability'] == 'reliable' and offered[0]['durability'] == 'volatile'
    offered = yaml.safe_load(by_topic['/sub/orders/heading'].metadata['offered_qos_profiles'])
    assert offered[0]['durability'] == 'transient_local'
    # The type hash is the one the publisher announced (rosidl's RIHS01).
    info = node.node.get_publishers_info_by_topic('/sub/measurement')
    assert by_topic['/sub/measurement'].metadata['topic_type_hash'] == str(info[0].topic_type_hash)

    names = [m.name for m in metadata]
    assert names[-1] == 'rosbag2' and [m.name for m in s_metadata][-1] == 'rosbag2'
    ours = yaml.safe_load(metadata[-1].metadata['serialized_metadata'])
    ref = yaml.safe_load(s_metadata[-1].metadata['serialized_metadata'])
    assert set(ours) == set(ref)
    assert ours['message_count'] == n + 2
    assert {t['topic_metadata']['name'] for t in ours['topics_with_message_count']} == set(RECORDED) | {'/sub/run_info'}
    run = {m.name: m.metadata for m in metadata}['sub_autopilot_run']
    assert run['scenario'] == 'unit' and float(run['speed_kt']) == 20.0
    assert run['git_revision'] == 'test-rev'
    assert yaml.safe_load(run['parameters']) == {'controller': {'period_s': 0.1}}


def test_a_stall_resend_copy_is_recorded_once_and_a_repeat_elsewhere_twice(ros_process, ros_node, wait_for, tmp_path):
    """A hand-shake message sent again byte for byte (a stalled lockstep node's re-send) is a
    copy: counted, not written.  The same bytes on another topic, or a message that only looks
    alike (another stamp), are written every time."""
    node = ros_node
    meas_pub = node.publisher('/sub/measurement', Measurement, node.qos(depth=100))
    order_pub = node.publisher('/sub/orders/heading', HeadingOrder, node.qos(depth=100, transient_local=True))
    diags = node.collect('/diagnostics', DiagnosticArray)
    bag = tmp_path / 'copies.mcap'
    rec = _start_recorder(ros_process, bag)
    node.wait_for_subscribers(meas_pub, proc=rec)
    node.wait_for_subscribers(order_pub, proc=rec)

    def meas(sec, depth):
        m = Measurement(depth=depth, speed=10.0)
        m.header.stamp.sec = sec
        return m

    for m in (meas(0, 30.0), meas(0, 30.0), meas(1, 30.0), meas(1, 30.0), meas(1, 30.0), meas(2, 31.0)):
        meas_pub.publish(m)
    for _ in range(2):
        order_pub.publish(HeadingOrder(heading=0.5))
    wait_for(
        lambda: _diag_count(diags) >= 3 + 2 + 1 and _diag_value(diags, 'copies dropped') == '3',
        timeout=30,
        proc=rec,
        what='3 measurements, 2 orders and 3 copies dropped reported',
    )
    assert rec.stop() == 0, rec.output()
    with open(bag, 'rb') as f:
        decoded = [
            (ch.topic, d)
            for _, ch, _, d in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages()
        ]
    assert [(d.header.stamp.sec, d.depth) for t, d in decoded if t == '/sub/measurement'] == [
        (0, 30.0),
        (1, 30.0),
        (2, 31.0),
    ]
    assert len([d for t, d in decoded if t == '/sub/orders/heading']) == 2


def test_recorder_starts_from_its_parameter_file_and_closes_on_sigterm(ros_process, ros_node, wait_for, tmp_path):
    pub = ros_node.publisher('/sub/measurement', Measurement, ros_node.qos(depth=100))
    bag = tmp_path / 'term.mcap'
    rec = ros_process(
        'recorder_node',
        params_file=REPO / 'config' / 'params' / 'recorder.yaml',
        params={'bag_path': str(bag), 'autostart': True},
    )
    ros_node.wait_for_subscribers(pub, proc=rec)
    for i in range(20):
        pub.publish(Measurement(heading=float(i)))
    diags = ros_node.collect('/diagnostics', DiagnosticArray)
    wait_for(
        lambda: _diag_count(diags, '/sub/measurement') >= 20, timeout=30, proc=rec, what='20 recorded measurements'
    )
    rec.send_signal(signal.SIGTERM)
    assert rec.wait(timeout=15) == 0, rec.output()
    assert bagio.is_complete(bag)
    with open(bag, 'rb') as f:
        summary = make_reader(f).get_summary()
    channels = {c.topic: c.id for c in summary.channels.values()}
    assert summary.statistics.channel_message_counts[channels['/sub/measurement']] == 20
    # The file's topic list is the default: every topic of ARCHITECTURE.md is subscribed.
    from sub_autopilot.nodes.recorder import default_topics

    n = len([t for t in default_topics() if t != '/sub/run_info'])  # run info: the recorder's own
    assert f'recording {n} topics' in rec.output(), rec.output()


def test_sigkilled_recorder_loses_at_most_the_last_second(ros_process, ros_node, wait_for, tmp_path):
    pub = ros_node.publisher('/sub/measurement', Measurement, ros_node.qos(depth=1000))
    bag = tmp_path / 'killed.mcap'
    rec = _start_recorder(ros_process, bag)
    ros_node.wait_for_subscribers(pub, proc=rec)
    # 3 s of measurements at 100 Hz, numbered, then SIGKILL while still publishing.
    i = 0
    t_end = time.monotonic() + 3.0
    while time.monotonic() < t_end:
        m = Measurement(heading=float(i))
        m.header.stamp.sec = i
        pub.publish(m)
        i += 1
        time.sleep(0.01)
    kill_ns = time.time_ns()
    rec.kill()
    assert rec.returncode == -signal.SIGKILL
    published = i

    assert not bagio.is_complete(bag)
    # Readable up to the kill with the non-seeking reader, as bagio documents.
    seqs, pub_times = [], []
    with open(bag, 'rb') as f:
        reader = NonSeekingReader(f, decoder_factories=[DecoderFactory()])
        try:
            for _, ch, msg, dec in reader.iter_decoded_messages(log_time_order=False):
                if ch.topic == '/sub/measurement':
                    seqs.append(dec.header.stamp.sec)
                    pub_times.append(msg.publish_time)
        except McapError:
            pass
    assert seqs, 'nothing readable in the killed bag'
    assert seqs == list(range(len(seqs))), 'gap in the recorded prefix'
    lost_s = (kill_ns - pub_times[-1]) / 1e9
    print(f'SIGKILL: {len(seqs)} of {published} recorded, last one sent {lost_s:.3f} s before the kill')
    assert lost_s <= 1.0, (
        f'last recorded message was sent {lost_s:.2f} s before the kill ({len(seqs)} of {published} recorded)'
    )
    # bagio's tolerant reader and recover() give the same prefix, recover a complete file.
    assert [m.message.sequence for m in bagio.iter_messages(bag) if m.topic == '/sub/measurement'] == list(
        range(1, len(seqs) + 1)
    )
    fixed = tmp_path / 'fixed.mcap'
    assert bagio.recover(bag, fixed) == len(seqs) + 1  # + /sub/run_info
    with open(fixed, 'rb') as f:
        assert make_reader(f).get_summary().statistics.message_count == len(seqs) + 1


@pytest.mark.parametrize('case', ['missing_dir', 'full_disk', 'existing_file'])
def test_recorder_refuses_to_start_without_a_writable_bag(ros_process, tmp_path, case):
    params = {}
    if case == 'missing_dir':
        bag = tmp_path / 'no' / 'such' / 'dir' / 'run.mcap'
        expect = 'does not exist'
    elif case == 'full_disk':
        bag = tmp_path / 'run.mcap'
        params['min_free_mb'] = 1e12  # more than any disk: the free-space check must trip
        expect = 'MB free'
    else:
        bag = tmp_path / 'run.mcap'
        bag.write_bytes(b'earlier run')
        expect = 'already exists'
    rec = _start_recorder(ros_process, bag, **params)
    try:
        code = rec.wait(timeout=30)
    except Exception:
        pytest.fail(f'recorder kept running without a writable bag:\n{rec.output()}')
    assert code == 2, rec.output()
    assert 'cannot record' in rec.output() and expect in rec.output(), rec.output()
    if case == 'existing_file':
        assert bag.read_bytes() == b'earlier run'


def test_recorder_adapts_to_best_effort_publishers_and_discovers_unknown_topics(
    ros_process, ros_node, wait_for, tmp_path
):
    from std_msgs.msg import String

    node = ros_node
    # A best-effort publisher is incompatible with the recorder's reliable request: the
    # recorder must notice and re-subscribe best effort.
    meas_pub = node.publisher('/sub/measurement', Measurement, node.qos(depth=100, best_effort=True))
    # A topic outside the built-in table: its type comes from the graph.
    str_pub = node.publisher('/extra/note', String, node.qos(depth=100))
    diags = node.collect('/diagnostics', DiagnosticArray)
    bag = tmp_path / 'adapt.mcap'
    rec = _start_recorder(ros_process, bag, topics=['/sub/measurement', '/extra/note'])
    node.wait_for_subscribers(meas_pub, proc=rec)
    node.wait_for_subscribers(str_pub, proc=rec)

    def both_recorded():
        for i in range(5):
            meas_pub.publish(Measurement(depth=float(i)))
            str_pub.publish(String(data=f'note {i}'))
        return _diag_count(diags, '/sub/measurement') >= 5 and _diag_count(diags, '/extra/note') >= 5

    wait_for(
        both_recorded,
        timeout=30,
        interval=0.2,
        proc=rec,
        what='messages of the best-effort and the discovered topic in the bag',
    )
    assert 're-subscribing best effort' in rec.output(), rec.output()
    assert rec.stop() == 0, rec.output()
    with open(bag, 'rb') as f:
        r = make_reader(f, decoder_factories=[DecoderFactory()])
        schemas = {sc.name for sc in r.get_summary().schemas.values()}
        notes = [d.data for _, ch, _, d in r.iter_decoded_messages(topics=['/extra/note'])]
    assert 'std_msgs/msg/String' in schemas
    assert notes[:5] == [f'note {i}' for i in range(5)]


def _diag_value(diags, key):
    for arr in reversed(diags):
        for st in arr.status:
            if st.name == 'recorder':
                for kv in st.values:
                    if kv.key == key:
                        return kv.value
    return None


def test_recorder_bag_directory_live_run_info_parameter_events_and_foxglove(ros_process, ros_node, wait_for, tmp_path):
    """Default output is a rosbag2 bag directory; the run description is a latched /sub/run_info
    that a late subscriber receives, written once per change (never twice); a run-time
    run_parameters change is on /parameter_events and in the bag; the live view serves the
    recorded topics over Foxglove's WebSocket protocol, decodable with the advertised schema."""
    import json
    import struct

    from mcap.records import Schema
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    from sub_interfaces.msg import RunInfo

    from sub_autopilot import graph

    websockets_client = pytest.importorskip('websockets.sync.client')
    pytest.importorskip('foxglove', reason='foxglove-sdk not installed')
    node = ros_node
    meas_pub = node.publisher('/sub/measurement', Measurement, node.qos(depth=1000))
    diags = node.collect('/diagnostics', DiagnosticArray)
    rec = _start_recorder(
        ros_process,
        None,
        bag_path='',
        bag_dir=str(tmp_path),
        run_name='r1',
        topics=['/sub/measurement', '/parameter_events', '/sub/run_info'],
        foxglove_port=0,
    )
    node.wait_for_subscribers(meas_pub, proc=rec)
    # A subscriber that comes after the publication still gets the description (latched).
    infos = node.collect(graph.RUN_INFO.name, RunInfo, graph.RUN_INFO.reader.profile())
    wait_for(lambda: len(infos) >= 1, timeout=30, proc=rec, what='the latched /sub/run_info')
    assert infos[0].scenario == 'unit' and infos[0].git_revision == 'test-rev'
    wait_for(lambda: _diag_value(diags, 'foxglove') is not None, timeout=30, proc=rec, what='the live view port')
    url = _diag_value(diags, 'foxglove')
    assert url.startswith('ws://127.0.0.1:')

    m = Measurement(depth=42.5)
    m.header.stamp.sec = 1
    meas_pub.publish(m)  # the first message advertises the channel
    with websockets_client.connect(url, subprotocols=['foxglove.sdk.v1'], open_timeout=30) as ws:
        channels = {}
        deadline = time.monotonic() + 60
        while '/sub/measurement' not in channels:
            assert time.monotonic() < deadline, f'no /sub/measurement channel advertised: {sorted(channels)}'
            frame = ws.recv(timeout=30)
            if isinstance(frame, str) and json.loads(frame).get('op') == 'advertise':
                channels.update({c['topic']: c for c in json.loads(frame)['channels']})
        ch = channels['/sub/measurement']
        assert ch['encoding'] == 'cdr' and ch['schemaEncoding'] == 'ros2msg'
        assert '/sub/run_info' in channels
        ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [{'id': 7, 'channelId': ch['id']}]}))
        decode = DecoderFactory().decoder_for(
            'cdr', Schema(id=1, name=ch['schemaName'], encoding='ros2msg', data=ch['schema'].encode())
        )
        got = None
        k = 2
        while got is None:  # publish until one arrives after the subscription took effect
            assert time.monotonic() < deadline, 'no message streamed'
            m = Measurement(depth=40.0 + k)
            m.header.stamp.sec = k
            meas_pub.publish(m)
            try:
                frame = ws.recv(timeout=1.0)
            except TimeoutError:
                k += 1
                continue
            if isinstance(frame, bytes):
                op, sub_id, _ = struct.unpack_from('<BIQ', frame)
                assert op == 1 and sub_id == 7
                got = decode(frame[13:])
            k += 1
    assert got.depth == 40.0 + got.header.stamp.sec

    client = AsyncParameterClient(node.node, 'recorder')
    wait_for(client.services_are_ready, timeout=60, proc=rec, what='parameter services')
    new = yaml.safe_dump({'controller': {'period_s': 0.1, 'safe_state': 'hold'}})
    events_before = _diag_count(diags, '/parameter_events')
    fut = client.set_parameters([Parameter('run_parameters', value=new)])
    wait_for(fut.done, timeout=30, proc=rec, what='set run_parameters')
    assert fut.result().results[0].successful
    wait_for(lambda: len(infos) >= 2, timeout=30, proc=rec, what='the new /sub/run_info')
    assert yaml.safe_load(infos[-1].parameters)['controller']['safe_state'] == 'hold'
    # rclpy publishes the parameter event after the change took effect: wait until it is recorded.
    wait_for(
        lambda: _diag_count(diags, '/parameter_events') > events_before,
        timeout=30,
        proc=rec,
        what='the recorder to record the parameter event',
    )
    assert rec.stop() == 0, rec.output()

    bag = tmp_path / 'r1'
    assert sorted(p.name for p in bag.iterdir()) == ['metadata.yaml', 'r1_0.mcap']
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    ref = yaml.safe_load((SAMPLES / 'mcap_cdr_test' / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    # rosbag2's own (version 7) keys, plus version 9's ros_distro (as test_bagio checks in detail).
    assert set(info) == set(ref) | {'ros_distro'} and info['version'] == 9
    assert info['relative_file_paths'] == ['r1_0.mcap'] and info['storage_identifier'] == 'mcap'
    bc = bagio.scan(bag, {'/sub/run_info', '/parameter_events'})
    runs = [d for _, d in bc.messages['/sub/run_info']]
    assert len(runs) == 2, 'the run description is written once per change, not duplicated by the writer'
    assert yaml.safe_load(runs[-1].parameters)['controller']['safe_state'] == 'hold'
    assert yaml.safe_load(bc.metadata['sub_autopilot_run']['parameters'])['controller']['safe_state'] == 'hold'
    changed = [(e.node, p.name) for _, e in bc.messages['/parameter_events'] for p in e.changed_parameters]
    assert ('/recorder', 'run_parameters') in changed
