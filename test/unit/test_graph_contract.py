"""The graph's contract (sub_autopilot.graph), the stamp join, and the shape of the house."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from sub_autopilot import graph
from sub_autopilot.stamps import StampJoin, period_ns_of, stamp_time_s

REPO = Path(__file__).resolve().parents[2]


def test_the_analysis_decodes_the_topics_of_the_contract():
    from sub_autopilot.analysis import bag

    assert bag.TOPICS == graph.ANALYSIS_TOPICS


def test_order_topics_are_latched_reliable_with_a_depth_one_writer():
    assert set(graph.ORDER_TOPICS) == {'/sub/orders/heading', '/sub/orders/depth', '/sub/orders/accepted'}
    for name in ('/sub/orders/heading', '/sub/orders/depth'):
        t = graph.TOPICS[name]
        assert (t.writer.reliability, t.writer.durability, t.writer.depth) == ('reliable', 'transient_local', 1)
        assert (t.reader.reliability, t.reader.durability) == ('reliable', 'transient_local')
    # The accepted orders: latched and deep, so a late reader gets every order in force.
    acc = graph.ACCEPTED_ORDER
    assert acc.writer == acc.reader == graph.Qos('reliable', 'transient_local', graph.ACCEPTED_DEPTH)
    assert graph.ACCEPTED_DEPTH > 2 + 16  # one per axis + Envelope().max_pending waiting
    # The run's description is the one other latched topic.
    others = [t for t in graph.TOPICS.values() if t.name not in graph.ORDER_TOPICS + (graph.RUN_INFO.name,)]
    assert all(not t.latched for t in others) and graph.RUN_INFO.latched


def test_the_shipped_recorder_parameters_list_every_topic_of_the_contract():
    import yaml

    data = yaml.safe_load((REPO / 'config' / 'params' / 'recorder.yaml').read_text())
    assert data['recorder']['ros__parameters']['topics'] == list(graph.TOPICS)


def test_check_time_mode_names_the_allowed_values():
    assert graph.check_time_mode('realtime') == 'realtime'
    with pytest.raises(ValueError, match='lockstep'):
        graph.check_time_mode('bogus')


def test_stamp_join_pairs_equal_stamps_oldest_first_whatever_the_arrival_order():
    j = StampJoin()
    j.put_b(200, 'd2')
    j.put_a(200, 'y2')
    j.put_a(100, 'y1')
    j.put_b(100, 'd1')
    assert j.pop() == (100, 'y1', 'd1')
    assert j.pop() == (200, 'y2', 'd2')
    assert j.pop() is None and len(j) == 0


def test_stamp_join_ignores_late_copies_and_drops_orphans_older_than_a_pair():
    j = StampJoin()
    j.put_a(100, 'y1')
    j.put_a(200, 'y2')
    j.put_b(200, 'd2')
    assert j.pop() == (200, 'y2', 'd2')
    assert len(j) == 0  # y1 can no longer be paired: dropped
    assert not j.put_a(200, 'copy') and not j.put_b(100, 'old')
    assert j.last_ns == 200


def test_stamps_are_whole_periods():
    assert period_ns_of(0.1) == 100_000_000
    assert stamp_time_s(3 * 100_000_000, 100_000_000, 0.1) == 3 * 0.1
    for bad in (0.0, -1.0, float('nan'), 11.0):
        with pytest.raises(ValueError, match='period_s'):
            period_ns_of(bad)


def _imports(path: Path, top_level_only: bool = False):
    tree = ast.parse(path.read_text())
    for node in tree.body if top_level_only else ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            yield node.module


def test_the_vehicle_core_imports_neither_the_autopilot_nor_ros():
    bad = {
        (p.name, m)
        for p in (REPO / 'sub_sim').glob('*.py')
        for m in _imports(p)
        if m.split('.')[0] in ('sub_autopilot', 'rclpy', 'sub_interfaces')
    }
    assert not bad, bad


def test_the_cores_and_the_contract_import_no_ros_at_import_time():
    cores = [
        'graph.py',
        'stamps.py',
        'errors.py',
        'goal.py',
        'nodes/config.py',
        'autopilot.py',
        'orders.py',
        'mbc.py',
        'schedule.py',
        'actuator.py',
        'sil/lockstep.py',
        'sil/scenarios.py',
        'sil/faults.py',
    ]
    bad = {(c, m) for c in cores for m in _imports(REPO / 'sub_autopilot' / c, True) if m.split('.')[0] == 'rclpy'}
    assert not bad, bad


def test_the_nodes_are_module_level_classes_without_factories():
    for name in ('plant', 'controller', 'actuator', 'recorder'):
        src = (REPO / 'sub_autopilot' / 'nodes' / f'{name}.py').read_text()
        tree = ast.parse(src)
        classes = [n.name for n in tree.body if isinstance(n, ast.ClassDef)]
        assert f'{name.capitalize()}Node' in classes, (name, classes)
        assert '_make_node_class' not in src
