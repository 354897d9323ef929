"""The one lookup of the shipped configuration data (``config/`` of the repository).

Every YAML the project ships (vehicles, designs, scenarios, criteria, node parameters)
is found through :func:`config_dir`, whatever way the code was installed:

1. ``$SUB_CONFIG_DIR`` if set (a whole ``config/`` tree, e.g. a user's own copy);
2. the source tree, ``<repo>/config`` next to the package (a checkout, ``pip install -e .``,
   colcon's ``--symlink-install``: the module's real path is in the source tree, whose
   ``config/`` is the truth);
3. the data files of the installed ``sub_autopilot`` distribution: ``setup.py`` installs
   ``config/`` as ``share/sub_autopilot/config/`` under the install scheme's data
   directory, which for a wheel is where pip puts it (``<venv>/share``, ``~/.local/share``
   with ``--user``, ``<prefix>/share`` with ``--prefix``); the distribution's RECORD says
   where, so no guess is needed;
4. ``share/sub_autopilot/config`` of ``sys.prefix`` and of each ``AMENT_PREFIX_PATH``
   entry (a colcon install without symlinks, an apt-style ROS prefix).

The lookup lives in ``sub_sim``, the lowest package of the distribution (``sub_autopilot``
imports ``sub_sim``, never the reverse), so the plant core can use it too.
"""

from __future__ import annotations

import os
import sys
from functools import lru_cache
from pathlib import Path
from typing import List, Optional

__all__ = [
    "ConfigNotFound",
    "config_dir",
    "config_file",
    "config_candidates",
    "read_yaml",
    "DISTRIBUTION",
    "SHARE_SUBDIR",
]

#: Name of the distribution (setup.py ``name``) and of its ament share directory.
DISTRIBUTION = "sub_autopilot"
#: Where setup.py installs ``config/`` (relative to the data directory / an install prefix).
SHARE_SUBDIR = Path("share") / DISTRIBUTION / "config"


class ConfigNotFound(FileNotFoundError):
    """No shipped configuration directory or file of that name (the message lists where it looked)."""


@lru_cache(maxsize=1)
def _installed_root() -> Optional[Path]:
    """``share/sub_autopilot/config`` of the installed distribution, from its RECORD."""
    try:
        from importlib import metadata

        dist = metadata.distribution(DISTRIBUTION)
    except Exception:  # noqa: BLE001  (not installed, or broken metadata)
        return None
    marker = SHARE_SUBDIR.as_posix() + "/"
    for f in dist.files or ():
        posix = f.as_posix()
        i = posix.find(marker)
        if i >= 0:
            located = Path(dist.locate_file(posix[: i + len(marker) - 1]))
            return Path(os.path.normpath(located))
    return None


def config_candidates() -> List[Path]:
    """The ``config/`` roots searched, in order (see the module docstring)."""
    out: List[Path] = []
    env = os.environ.get("SUB_CONFIG_DIR")
    if env:
        out.append(Path(env))
    out.append(Path(os.path.realpath(__file__)).parent.parent / "config")
    installed = _installed_root()
    if installed is not None:
        out.append(installed)
    out.append(Path(sys.prefix) / SHARE_SUBDIR)
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            out.append(Path(prefix) / SHARE_SUBDIR)
    seen, unique = set(), []
    for p in out:
        if p not in seen:
            seen.add(p)
            unique.append(p)
    return unique


def config_dir(kind: str = "") -> Path:
    """The shipped ``config/<kind>`` directory (``kind`` e.g. ``'vehicle'``, ``'designs'``,
    ``'scenarios'``, ``'criteria'``, ``'params'``; empty: ``config/`` itself).

    Raises
    ------
    ConfigNotFound
        If no candidate root has it (the message lists the places searched).
    """
    searched = []
    for root in config_candidates():
        d = root / kind if kind else root
        if d.is_dir():
            return d
        searched.append(str(d))
    raise ConfigNotFound(
        f"no shipped config/{kind} directory; searched: {', '.join(searched)} (set SUB_CONFIG_DIR to a config/ tree)"
    )


def config_file(kind: str, name: str, must_exist: bool = True) -> Path:
    """``config/<kind>/<name>`` in the first root that has that file.

    With ``must_exist=False`` a missing file gives the path it would have in the first
    root that has ``config/<kind>`` (or in the source tree), so that an import-time default
    never raises and the later ``open`` names the path.
    """
    searched = []
    for root in config_candidates():
        p = root / kind / name
        if p.is_file():
            return p
        searched.append(str(p))
    if must_exist:
        raise ConfigNotFound(
            f"shipped file config/{kind}/{name} not found; searched: "
            f"{', '.join(searched)} (set SUB_CONFIG_DIR to a config/ tree)"
        )
    try:
        return config_dir(kind) / name
    except ConfigNotFound:
        return config_candidates()[0] / kind / name


def read_yaml(path, what: str, error=ValueError):
    """The YAML document in ``path``, or ``error`` with one line: ``<what> <path>: <reason>``.

    The reason is "no such file", "cannot read it (<strerror>)" or "not valid YAML (<problem>
    at line L, column C)" -- never PyYAML's multi-line message.  ``error`` is the caller's
    exception class (a ``ValueError`` subclass of its concept: the vehicle's, the
    configuration's).
    """
    import yaml

    p = os.fspath(path)
    try:
        with open(p, encoding="utf-8") as fh:
            # libyaml's parser when PyYAML has it (the design records load ~10x faster), same documents.
            return yaml.load(fh, Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
    except FileNotFoundError:
        raise error(f"{what} {p}: no such file") from None
    except IsADirectoryError:
        raise error(f"{what} {p}: is a directory, not a file") from None
    except OSError as exc:
        raise error(f"{what} {p}: cannot read it ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise error(f"{what} {p}: not a text file ({exc.reason} at byte {exc.start})") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or type(exc).__name__
        raise error(f"{what} {p}: not valid YAML ({problem}{where})") from None
