"""sub_sim.config_data: the one lookup of the shipped config/ that every loader uses."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from sub_sim import config_data
from sub_sim.config_data import ConfigNotFound, config_dir, config_file

REPO = Path(__file__).resolve().parents[2]


def test_source_tree_config_is_found_for_every_kind():
    for kind in ('vehicle', 'designs', 'scenarios', 'criteria', 'params'):
        assert config_dir(kind) == REPO / 'config' / kind
    assert config_file('vehicle', 'thesis_vehicle.yaml') == REPO / 'config/vehicle/thesis_vehicle.yaml'


def test_every_loader_goes_through_the_one_lookup(tmp_path, monkeypatch):
    """A config/ tree named by SUB_CONFIG_DIR comes first for scenarios, designs, criteria."""
    root = tmp_path / 'config'
    for kind in ('scenarios', 'designs', 'criteria'):
        shutil.copytree(REPO / 'config' / kind, root / kind)
    (root / 'scenarios' / 'only_here.yaml').write_text((REPO / 'config/scenarios/step.yaml').read_text())
    monkeypatch.setenv('SUB_CONFIG_DIR', str(root))
    monkeypatch.delenv('SUB_SCENARIOS_DIR', raising=False)
    monkeypatch.delenv('SUB_DESIGNS_DIR', raising=False)
    from sub_autopilot.analysis.criteria import default_criteria_path
    from sub_autopilot.design.records import config_dir as designs_dir
    from sub_autopilot.sil.scenarios import list_scenarios, scenario_dir

    assert Path(scenario_dir()) == root / 'scenarios' and 'only_here' in list_scenarios()
    assert Path(designs_dir()) == root / 'designs'
    assert default_criteria_path() == root / 'criteria' / 'thesis.yaml'
    # A kind the override lacks falls back to the next root (the source tree).
    assert config_dir('vehicle') == REPO / 'config' / 'vehicle'


def test_missing_file_names_the_places_searched(monkeypatch):
    with pytest.raises(ConfigNotFound, match=r'config/vehicle/nosuch\.yaml not found; searched: .*'):
        config_file('vehicle', 'nosuch.yaml')
    with pytest.raises(ConfigNotFound, match='no shipped config/nosuchkind'):
        config_dir('nosuchkind')
    # The import-time default never raises; it names where the file would be.
    assert config_file('vehicle', 'nosuch.yaml', must_exist=False) == REPO / 'config/vehicle/nosuch.yaml'


def test_installed_data_is_located_through_the_distribution_record(monkeypatch, tmp_path):
    """A wheel's data files land under the scheme's data dir; the RECORD says where."""
    share = tmp_path / 'prefix' / 'share' / 'sub_autopilot' / 'config' / 'vehicle'
    share.mkdir(parents=True)
    (share / 'thesis_vehicle.yaml').write_text('x: 1\n')

    class Dist:
        files = [Path('../../../share/sub_autopilot/config/vehicle/thesis_vehicle.yaml')]

        def locate_file(self, p):
            return tmp_path / 'prefix' / 'lib' / 'python3' / 'site-packages' / p

    from importlib import metadata

    monkeypatch.setattr(metadata, 'distribution', lambda name: Dist())
    config_data._installed_root.cache_clear()
    try:
        assert config_data._installed_root() == tmp_path / 'prefix' / 'share' / 'sub_autopilot' / 'config'
        assert config_data._installed_root() in config_data.config_candidates()
    finally:
        config_data._installed_root.cache_clear()
