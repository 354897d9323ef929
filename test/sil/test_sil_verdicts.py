"""Verdicts on real bags (issue 11 item 7): one shipped ``nan_order`` run through the node graph
(its rejected orders leave the previous ones in force), judged by ``sub-analyze`` as recorded, cut to 30 % (closed properly, and cut mid-file), and
without its ``/sub/orders/accepted`` topic (a bag from before it existed)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

pytest.importorskip('rclpy', reason='rclpy not installed: run scripts/setup.sh')
pytest.importorskip('sub_interfaces', reason='sub_interfaces not built: run scripts/setup.sh')

from mcap.reader import make_reader  # noqa: E402
from mcap.writer import Writer  # noqa: E402
from mcap_ros2.decoder import DecoderFactory  # noqa: E402

from sub_autopilot import bagio  # noqa: E402
from sub_autopilot.analysis import cli  # noqa: E402
from sub_autopilot.analysis.bag import read_bag  # noqa: E402
from sub_autopilot.sil import runner  # noqa: E402

pytestmark = [pytest.mark.sil, pytest.mark.ros]


@pytest.fixture(scope='module')
def nan_bag(tmp_path_factory):
    d = tmp_path_factory.mktemp('verdicts')
    return runner.run('nan_order', plant='linear', bag_dir=d, run_name='nan_order').bag


def _decoded(bag, topic):
    """The decoded messages of ``topic`` in every file of the bag directory, in log order."""
    out = []
    for path in bagio.bag_files(bag)[1]:
        with open(path, 'rb') as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            out.extend(d for _, _, _, d in reader.iter_decoded_messages(topics=[topic]))
    return out


def test_invalid_orders_are_rejected_and_the_previous_ones_stay(nan_bag):
    status = _decoded(nan_bag, '/sub/controller/status')
    # Each rejection stays in the status until the next accepted order: count the changes.
    texts = [next((f for f in s.faults if 'rejected' in f), '') for s in status]
    rejected = [b for a, b in zip([''] + texts, texts) if b and b != a]
    assert len(rejected) == 5, rejected
    assert not any(' ft' in f or ' deg' in f for f in rejected), rejected  # SI on an SI interface
    assert all(s.mode == 'tracking' for s in status[1:])
    last = status[-1]
    assert last.heading_reference == pytest.approx(math.radians(10.0))
    assert last.depth_reference == pytest.approx(130.0 * 0.3048)
    run = read_bag(nan_bag)
    assert math.degrees(run.heading[-1]) == pytest.approx(10.0, abs=0.5)
    assert run.depth[-1] / 0.3048 == pytest.approx(130.0, abs=1.5)


def _mcap(bag):
    """The one MCAP file of the bag directory ``bag``."""
    (path,) = bagio.bag_files(bag)[1]
    return Path(path)


def rewrite(src, dst, keep):
    """Copy the MCAP ``src`` into a properly closed ``dst`` with the messages ``keep(channel, message)``."""
    with open(src, 'rb') as f, open(dst, 'wb') as g:
        r = make_reader(f)
        header = r.get_header()
        w = Writer(g)
        w.start(profile=header.profile, library=header.library)
        schemas, channels = {}, {}
        for schema, channel, message in r.iter_messages(log_time_order=False):
            if not keep(channel, message):
                continue
            if schema.id not in schemas:
                schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channels:
                channels[channel.id] = w.register_channel(
                    channel.topic, channel.message_encoding, schemas[schema.id], channel.metadata
                )
            w.add_message(channels[channel.id], message.log_time, message.data, message.publish_time)
        for md in r.iter_metadata():
            w.add_metadata(md.name, md.metadata)
        w.finish()


def _analyze(bag, tmp_path, *extra):
    out = tmp_path / 'report'
    code = cli.main([str(bag), '--no-plot', '--json', '--out', str(out), *extra])
    rep = json.loads((out / (bag.stem + '.json')).read_text())
    return code, rep


def test_the_nan_order_run_is_judged_on_the_orders_the_controller_accepted(nan_bag, tmp_path):
    run = read_bag(nan_bag)
    assert run.meta['orders_from'] == '/sub/orders/accepted'
    assert run.meta['complete'] and 'covers the run' in run.meta['completeness']
    # Only the two valid orders (10 deg, 130 ft); the five rejected ones are not judged.
    assert sorted((o.kind, round(o.value, 4)) for o in run.orders) == [
        ('depth', round(130 * 0.3048, 4)),
        ('heading', 0.1745),
    ]
    code, rep = _analyze(nan_bag, tmp_path)
    assert code == cli.EXIT_PASS and rep['verdict'] == 'PASS', [c for c in rep['criteria'] if c['status'] == 'fail']


def test_a_bag_without_the_accepted_orders_falls_back_to_the_order_topics_and_says_so(nan_bag, tmp_path):
    old = tmp_path / 'old.mcap'
    rewrite(_mcap(nan_bag), old, lambda ch, m: ch.topic != '/sub/orders/accepted')
    run = read_bag(old)
    assert run.meta['orders_from'].startswith('/sub/orders/heading')
    assert any('no /sub/orders/accepted' in w for w in run.meta['warnings'])


@pytest.mark.parametrize('how', ['closed', 'truncated'])
def test_a_bag_cut_to_30_percent_is_incomplete_never_a_pass(nan_bag, tmp_path, how):
    cut = tmp_path / f'cut_{how}.mcap'
    if how == 'closed':  # a run stopped early, bag closed properly: data to 90 of 300 s
        rewrite(_mcap(nan_bag), cut, lambda ch, m: m.log_time < 90 * 10**9 or ch.topic == '/sub/run_info')
    else:  # the file cut at 30 % of its bytes (no summary, no footer)
        data = _mcap(nan_bag).read_bytes()
        cut.write_bytes(data[: int(0.3 * len(data))])
    run = read_bag(cut)
    assert not run.meta['complete'], run.meta['completeness']
    code, rep = _analyze(cut, tmp_path)
    assert code == cli.EXIT_INCOMPLETE and rep['verdict'] == 'INCOMPLETE', rep['verdict']
    statuses = [c['status'] for c in rep['criteria']]
    assert 'undecided' in statuses and 'pass' not in [
        c['status'] for c in rep['criteria'] if c['order_index'] is not None and c['kind'] == 'depth'
    ]
    # Allowed by the user: judged on what it holds; the undecided ones are still not passes.
    code, rep = _analyze(cut, tmp_path, '--allow-incomplete')
    assert code == cli.EXIT_PASS and rep['verdict'] == 'PASS' and rep['allow_incomplete']
    assert sum(c['status'] == 'undecided' for c in rep['criteria']) == statuses.count('undecided')


def test_the_matrix_rejudges_a_cut_bag_as_incomplete(nan_bag, tmp_path):
    from sub_autopilot.sil import matrix

    bags = tmp_path / 'bags'
    bags.mkdir()
    rewrite(_mcap(nan_bag), bags / 'nan_order_20kt_nominal.mcap', lambda ch, m: True)
    cut = bags / 'nan_order_20kt_nominal_cut.mcap'
    rewrite(_mcap(nan_bag), cut, lambda ch, m: m.log_time < 90 * 10**9 or ch.topic == '/sub/run_info')
    res, _ = matrix.rejudge_bags(bags, tmp_path / 'out', None, False, None)
    verdicts = sorted((Path(c.bag).name, c.verdict) for c in res.cells)
    assert verdicts == [('nan_order_20kt_nominal.mcap', 'PASS'), ('nan_order_20kt_nominal_cut.mcap', 'INCOMPLETE')]
