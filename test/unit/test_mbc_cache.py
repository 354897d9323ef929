"""The compensator grid cache (sub_autopilot.mbc): warm equals cold, a corrupt entry is rebuilt."""

import numpy as np

from sub_autopilot.mbc import CACHE_ENV, DiscreteMBC, cache_dir
from sub_autopilot.schedule import load_schedule


def test_cache_warm_equals_cold_and_corrupt_entries_are_rebuilt(tmp_path, monkeypatch):
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "c"))
    assert cache_dir() == tmp_path / "c"
    sch = load_schedule("plant")
    ref = DiscreteMBC(sch, 0.1, cache=False)
    cold = DiscreteMBC(sch, 0.1)
    files = list((tmp_path / "c").glob("compensator-*.npz"))
    assert len(files) == 1
    warm = DiscreteMBC(sch, 0.1)
    for m in (cold, warm):
        assert all(np.array_equal(a, b) for a, b in zip(m._K, ref._K))
    # another period is another entry
    DiscreteMBC(sch, 0.2)
    assert len(list((tmp_path / "c").glob("compensator-*.npz"))) == 2
    # corrupt: truncated file, then a well-formed file with wrong numbers
    files[0].write_bytes(files[0].read_bytes()[:100])
    again = DiscreteMBC(sch, 0.1)
    assert all(np.array_equal(a, b) for a, b in zip(again._K, ref._K))
    with np.load(files[0]) as z:
        K, key = np.array(z["K"]), str(z["key"])
        checksum = str(z["checksum"])
    K[3, 0, 0] += 1.0
    np.savez(files[0], K=K, key=np.array(key), checksum=np.array(checksum))
    again = DiscreteMBC(sch, 0.1)
    assert all(np.array_equal(a, b) for a, b in zip(again._K, ref._K))


def test_unwritable_cache_dir_still_builds(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    monkeypatch.setenv(CACHE_ENV, str(blocker / "sub"))
    sch = load_schedule("plant")
    m = DiscreteMBC(sch, 0.1)
    assert len(m._K) == len(m.grid_kt)
