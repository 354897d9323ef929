"""rosbag2 bags without ROS: write MCAP (crash-safe), read MCAP and sqlite3, one error family.

What is rosbag2-specific lives here; MCAP itself is the ``mcap`` package's
(:class:`mcap.writer.Writer` writes chunks, indexes, statistics, summary and CRCs;
:class:`mcap.stream_reader.StreamReader` reads records), sqlite3 storage is rosbags'
(:class:`rosbags.rosbag2.Reader`), ``.msg`` parsing is rosbags'
(:func:`rosbags.typesys.get_types_from_msg`) and CDR decoding is mcap-ros2-support's.

Writing (:class:`BagWriter`), as rosbag2's MCAP storage plugin writes (compare with
``test/data/rosbag2/``):

* ``path`` ending in ``.mcap``: that one file.  Any other ``path``: a **bag directory** as
  ``ros2 bag record`` writes it, ``<path>/<name>_0.mcap`` plus ``<path>/metadata.yaml``
  (written at :meth:`BagWriter.close`).
* Header profile ``ros2``; one Schema per type, name ``pkg/msg/Type``, encoding
  ``ros2msg``, data = the type's ``.msg`` text then, depth first and once each, every
  nested type as ``"\\n" + "=" * 80 + "\\nMSG: pkg/Type\\n" + text``
  (:class:`MessageDefinitions`, from the installed ``share/<pkg>/msg/``).
* One Channel per topic, encoding ``cdr``, metadata ``offered_qos_profiles`` (YAML list
  of :func:`qos_profile` maps, metadata version 9 spelling) and ``topic_type_hash``.
* Messages: the CDR bytes as received, ``log_time`` = receive time, ``publish_time`` =
  send time, ``sequence`` = per-topic count from 1.
* Metadata record ``rosbag2``/``serialized_metadata`` (BagMetadata YAML, version 9)
  written empty at open and complete at close, as rosbag2 does (readers take the last);
  record ``sub_autopilot_run`` {scenario, speed_kt, parameters (YAML), git_revision}
  (:meth:`BagWriter.add_run_metadata`).

Crash safety: messages are collected into a chunk of at most ``chunk_size`` bytes,
which :meth:`mcap.writer.Writer.flush` closes, writes with its message indexes and hands
to the operating system at the latest ``flush_interval_s`` (wall clock, default 0.5 s)
after its first message: by the next :meth:`BagWriter.write`, or by
:meth:`BagWriter.flush_if_due`, which the recorder calls from a 0.25 s timer.  A SIGKILL
therefore loses at most the chunk being filled (measured in ``test/unit/test_bagio.py``
by killing a writing process).  ``fsync=True`` also survives a power cut.

Reading (:func:`scan`, used by :func:`sub_autopilot.analysis.bag.read_bag`): a ``.mcap``
file, a ``.db3`` file, or a bag directory (``metadata.yaml`` names the storage and the
files; without it, the ``.mcap`` or ``.db3`` files in it).  MCAP is read linearly, so a
file that a killed writer left without summary and footer is read up to its last
complete record (``truncated``); :func:`recover` rewrites such a file complete
(``ros2 bag reindex`` is the rosbag2 equivalent).

Errors: every failure is a :class:`BagError` (``exit_code`` is what the CLIs exit with):
:class:`BagWriteError` (also an ``OSError``: directory missing, unwritable, disk full,
bag exists; raised by the constructor before anything runs), :class:`BagCorrupt`,
:class:`BagTruncated`, :class:`BagMissingTopics`, :class:`DefinitionNotFound`.
"""

from __future__ import annotations

import json
import os
import queue
import shutil
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, Iterable, Iterator, List, Mapping, Optional, Sequence, Tuple, Union

import yaml

from . import graph as _graph

__all__ = [
    'BagError',
    'BagWriteError',
    'BagCorrupt',
    'BagTruncated',
    'BagMissingTopics',
    'DefinitionNotFound',
    'MessageDefinitions',
    'BagWriter',
    'qos_profile',
    'RUN_METADATA_NAME',
    'ROSBAG2_METADATA_NAME',
    'MAGIC',
    'is_complete',
    'iter_records',
    'iter_messages',
    'read_metadata',
    'recover',
    'repair_bag',
    'bag_is_complete',
    'git_revision',
    'RawMessage',
    'BagContents',
    'scan',
    'bag_files',
    'rosbag2_metadata',
    'RUN_INFO_TOPIC',
    'RUN_INFO_TYPE',
    'RUN_INFO_QOS',
    'run_info_cdr',
    'run_info_record',
]

PathLike = Union[str, os.PathLike]
MAGIC = b'\x89MCAP0\r\n'
RUN_METADATA_NAME = 'sub_autopilot_run'
#: The run's description as a topic (latched): it survives conversions that drop MCAP metadata.
RUN_INFO_TOPIC = _graph.RUN_INFO.name
RUN_INFO_TYPE = _graph.RUN_INFO.type_name
ROSBAG2_METADATA_NAME = 'rosbag2'
ROSBAG2_METADATA_VERSION = 9
LIBRARY = 'sub_autopilot.bagio'
SEPARATOR = '\n' + '=' * 80 + '\n'
_INFINITE = {'sec': 9223372036, 'nsec': 854775807}  # rmw's infinite duration, as rosbag2 writes it
_NO_TIME = 9223372036854775807  # rosbag2's starting_time of an empty bag
_MESSAGE_OVERHEAD = 31  # bytes of an MCAP Message record besides its data (opcode, length, fields)


# --------------------------------------------------------------------------- errors
class BagError(Exception):
    """A bag that cannot be written or analysed.  ``exit_code``: what the CLIs exit with."""

    exit_code = 3


class BagWriteError(BagError, OSError):
    """The bag cannot be written (directory missing or unwritable, disk full, bag exists)."""


class BagCorrupt(BagError):
    """Not a bag, or damaged records inside a file whose end is intact."""


class BagTruncated(BagError):
    """Truncated file with no usable data before the cut."""


class BagMissingTopics(BagError):
    """Expected topics are absent or have no messages; ``missing`` lists them."""

    exit_code = 4

    def __init__(self, path, missing, present):
        self.missing = list(missing)
        self.present = list(present)
        super().__init__(
            f"{path}: missing topics: {', '.join(self.missing)} "
            f"(topics with messages in the bag: {', '.join(self.present) or 'none'})"
        )


class DefinitionNotFound(BagError, LookupError):
    """No ``.msg`` file for a message type in any of the searched prefixes."""


# --------------------------------------------------------------------------- definitions
def _split_type(type_name: str) -> Tuple[str, str]:
    """``'pkg/msg/Type'`` or ``'pkg/Type'`` -> ``('pkg', 'Type')``."""
    parts = type_name.strip().split('/')
    if len(parts) == 3 and parts[1] == 'msg':
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise ValueError(f"message type {type_name!r} is not of the form 'pkg/msg/Type' or 'pkg/Type'")


def _nested_types(text: str, type_name: str) -> List[str]:
    """Non-primitive field types of a ``.msg`` text, in field order, as ``pkg/Type``
    (parsed by rosbags, which resolves ``Header`` and same-package names)."""
    from rosbags.typesys import get_types_from_msg
    from rosbags.interfaces import Nodetype

    pkg, name = _split_type(type_name)
    full = f'{pkg}/msg/{name}'
    try:
        _, fields = get_types_from_msg(text, full)[full]
    except Exception as exc:  # noqa: BLE001  (rosbags' parser errors)
        raise ValueError(f'{full}: cannot parse its .msg text: {exc}') from exc
    out = []
    for _, (kind, detail) in fields:
        if kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            kind, detail = detail[0]
        if kind == Nodetype.NAME:
            dpkg, dname = _split_type(detail)
            out.append(f'{dpkg}/{dname}')
    return out


class MessageDefinitions:
    """``.msg`` texts, ``ros2msg`` schemas and type hashes of installed message types.

    ``prefixes``: install prefixes holding ``share/<pkg>/msg/<Type>.msg`` (and rosidl's
    ``<Type>.json`` with the type hash); default the ``AMENT_PREFIX_PATH`` entries, then
    ``sys.prefix`` (where the ROS 2 pip wheels put ``share/``).  ``extra``:
    ``{'pkg/msg/Type': msg_text}`` used first (tests, types that are not installed).
    """

    def __init__(self, prefixes: Optional[Sequence[PathLike]] = None, extra: Optional[Mapping[str, str]] = None):
        if prefixes is None:
            prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
            prefixes.append(sys.prefix)
        self.prefixes = [Path(p) for p in prefixes]
        self._texts: Dict[str, str] = {}
        for k, v in (extra or {}).items():
            pkg, name = _split_type(k)
            self._texts[f'{pkg}/{name}'] = v

    def _find(self, pkg: str, name: str, suffix: str) -> Optional[Path]:
        for prefix in self.prefixes:
            path = prefix / 'share' / pkg / 'msg' / (name + suffix)
            if path.is_file():
                return path
        return None

    def msg_text(self, type_name: str) -> str:
        """The ``.msg`` text of one type (no nested definitions)."""
        pkg, name = _split_type(type_name)
        key = f'{pkg}/{name}'
        if key not in self._texts:
            path = self._find(pkg, name, '.msg')
            if path is None:
                searched = ', '.join(str(p) for p in self.prefixes) or '(none)'
                raise DefinitionNotFound(
                    f'no definition of {pkg}/msg/{name}: share/{pkg}/msg/{name}.msg is in '
                    f'none of the prefixes {searched} (source the workspace: scripts/env.sh)'
                )
            self._texts[key] = path.read_text(encoding='utf-8')
        return self._texts[key]

    def schema_text(self, type_name: str) -> str:
        """The ``ros2msg`` schema of ``type_name``: its text and every nested type's."""
        pkg, name = _split_type(type_name)
        root = f'{pkg}/{name}'
        parts, seen = [self.msg_text(root)], {root}

        def visit(key: str) -> None:
            for dep in _nested_types(self.msg_text(key), key):
                if dep not in seen:
                    seen.add(dep)
                    parts.append(f'{SEPARATOR}MSG: {dep}\n{self.msg_text(dep)}')
                    visit(dep)

        visit(root)
        return ''.join(parts)

    def type_hash(self, type_name: str) -> str:
        """``RIHS01_...`` hash of the type from its installed ``.json``, or '' if unknown."""
        pkg, name = _split_type(type_name)
        path = self._find(pkg, name, '.json')
        try:
            data = json.loads(path.read_text(encoding='utf-8')) if path else {}
        except (OSError, ValueError):
            return ''
        for entry in data.get('type_hashes', []):
            if entry.get('type_name') == f'{pkg}/msg/{name}':
                return str(entry.get('hash_string', ''))
        return ''


class _SchemaTexts(MessageDefinitions):
    """Definitions taken verbatim from existing schemas (full text incl. nested types), then
    from ``fallback``."""

    def __init__(self, texts: Mapping[str, str], fallback: MessageDefinitions):
        super().__init__(prefixes=[])
        self._full, self._fallback = dict(texts), fallback

    def schema_text(self, type_name: str) -> str:
        pkg, name = _split_type(type_name)
        full = self._full.get(f'{pkg}/msg/{name}')
        return full if full is not None else self._fallback.schema_text(type_name)

    def type_hash(self, type_name: str) -> str:
        return ''


# --------------------------------------------------------------------------- QoS
_HISTORY = {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'}
_RELIABILITY = {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown', 4: 'best_available'}
_DURABILITY = {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown', 4: 'best_available'}
_LIVELINESS = {0: 'system_default', 1: 'automatic', 3: 'manual_by_topic', 4: 'unknown', 5: 'best_available'}


def _policy(value, table: Mapping[int, str], what: str) -> str:
    """A QoS policy as rosbag2 (metadata v9) spells it, from a name, an int or an enum."""
    if isinstance(value, str):
        if value.lower() in table.values():
            return value.lower()
        raise ValueError(f'unknown {what} policy {value!r} (one of {sorted(table.values())})')
    ivalue = int(getattr(value, 'value', value))
    if ivalue not in table:
        raise ValueError(f'unknown {what} policy value {value!r}')
    return table[ivalue]


def _duration(value) -> Dict[str, int]:
    if value is None:
        return dict(_INFINITE)
    if isinstance(value, Mapping):
        return {'sec': int(value['sec']), 'nsec': int(value['nsec'])}
    ns = int(value.nanoseconds) if hasattr(value, 'nanoseconds') else int(round(float(value) * 1e9))
    if ns <= 0:  # rclpy reports "unspecified" as 0; rosbag2 records the infinite duration
        return dict(_INFINITE)
    return {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}


def qos_profile(
    reliability='reliable',
    durability='volatile',
    history='keep_last',
    depth=10,
    deadline=None,
    lifespan=None,
    liveliness='automatic',
    liveliness_lease_duration=None,
    avoid_ros_namespace_conventions=False,
) -> Dict[str, object]:
    """One QoS map as rosbag2 writes it in ``offered_qos_profiles`` (metadata version 9).

    Policies are names (``'reliable'``), ints or rclpy enums; durations are seconds,
    ``{'sec', 'nsec'}`` maps, rclpy ``Duration`` or ``None``/0 for infinite.
    """
    return {
        'history': _policy(history, _HISTORY, 'history'),
        'depth': int(depth),
        'reliability': _policy(reliability, _RELIABILITY, 'reliability'),
        'durability': _policy(durability, _DURABILITY, 'durability'),
        'deadline': _duration(deadline),
        'lifespan': _duration(lifespan),
        'liveliness': _policy(liveliness, _LIVELINESS, 'liveliness'),
        'liveliness_lease_duration': _duration(liveliness_lease_duration),
        'avoid_ros_namespace_conventions': bool(avoid_ros_namespace_conventions),
    }


#: How /sub/run_info is offered: latched, one sample.
RUN_INFO_QOS = qos_profile(
    reliability=_graph.RUN_INFO.writer.reliability,
    durability=_graph.RUN_INFO.writer.durability,
    depth=_graph.RUN_INFO.writer.depth,
)


def _yaml(data) -> str:
    return yaml.safe_dump(data, default_flow_style=False, sort_keys=False).rstrip('\n')


def rosbag2_metadata(
    topics: Iterable[Tuple[str, str, list, str, int]],
    start_ns: int,
    end_ns: int,
    count: int,
    files: Sequence[Tuple[str, int, int, int]],
    custom_data: Mapping[str, str],
    ros_distro: str,
    storage: str = 'mcap',
) -> Dict[str, object]:
    """rosbag2's BagMetadata (version 9) as a plain dict.

    ``topics``: ``(name, type, offered_qos_profiles, type_description_hash, message_count)``;
    ``files``: ``(relative path, first log time, last log time, message count)``.
    ``metadata.yaml`` holds it under ``rosbag2_bagfile_information:``; the MCAP ``rosbag2``
    record holds it without that key.
    """
    start = start_ns if count else _NO_TIME
    duration = (end_ns - start_ns) if count else 0
    return {
        'version': ROSBAG2_METADATA_VERSION,
        'storage_identifier': storage,
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': count,
        'topics_with_message_count': [
            {
                'topic_metadata': {
                    'name': name,
                    'type': type_name,
                    'serialization_format': 'cdr',
                    'offered_qos_profiles': list(qos),
                    'type_description_hash': thash,
                },
                'message_count': n,
            }
            for name, type_name, qos, thash, n in sorted(topics)
        ],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [f[0] for f in files],
        'files': [
            {
                'path': f,
                'starting_time': {'nanoseconds_since_epoch': fs if n else _NO_TIME},
                'duration': {'nanoseconds': (fe - fs) if n else 0},
                'message_count': n,
            }
            for f, fs, fe, n in files
        ],
        'custom_data': dict(custom_data) or None,
        'ros_distro': ros_distro,
    }


# --------------------------------------------------------------------------- run description
def run_info_cdr(
    definitions: MessageDefinitions,
    scenario: str,
    speed_kt: float,
    parameters: str,
    git_revision: str,
    stamp_ns: int = 0,
) -> bytes:
    """CDR bytes of a ``sub_interfaces/msg/RunInfo`` (what ``/sub/run_info`` carries; speed in
    m/s on the wire), encoded by rosbags from the installed definition."""
    from rosbags.typesys import Stores, get_typestore, get_types_from_msg
    from sub_sim.units import kt_to_mps

    store = get_typestore(Stores.EMPTY)
    text = definitions.schema_text(RUN_INFO_TYPE)
    for i, part in enumerate(text.split(SEPARATOR)):
        name = RUN_INFO_TYPE if i == 0 else part.split('\n', 1)[0][len('MSG: ') :]
        body = part if i == 0 else part.split('\n', 1)[1]
        store.register(get_types_from_msg(body, '%s/msg/%s' % _split_type(name)))
    T = store.types
    stamp = T['builtin_interfaces/msg/Time'](sec=int(stamp_ns // 1_000_000_000), nanosec=int(stamp_ns % 1_000_000_000))
    msg = T[RUN_INFO_TYPE](
        header=T['std_msgs/msg/Header'](stamp=stamp, frame_id=''),
        scenario=str(scenario),
        speed=float(kt_to_mps(float(speed_kt))),
        parameters=str(parameters),
        git_revision=str(git_revision),
    )
    return bytes(store.serialize_cdr(msg, RUN_INFO_TYPE))


def run_info_record(msg) -> Dict[str, str]:
    """A decoded RunInfo message as the ``sub_autopilot_run`` record's strings (speed in kt)."""
    from sub_sim.units import mps_to_kt

    return {
        'scenario': str(msg.scenario),
        'speed_kt': repr(round(float(mps_to_kt(msg.speed)), 9)),
        'parameters': str(msg.parameters),
        'git_revision': str(msg.git_revision),
    }


# --------------------------------------------------------------------------- writer
@dataclass
class _Topic:
    channel_id: int
    name: str
    type_name: str
    qos_profiles: List[Dict[str, object]]
    type_hash: str
    count: int = 0


class BagWriter:
    """Write one rosbag2 bag: a ``.mcap`` file, or a bag directory (see the module docstring).

    Parameters
    ----------
    path : path
        ``.../name.mcap``: that file.  Otherwise a bag directory ``path`` holding
        ``<name>_0.mcap`` and ``metadata.yaml``.  Must not exist; its parent directory must
        exist and be writable.
    definitions : MessageDefinitions, optional
        Where the schemas come from (default: the installed packages).
    chunk_size : int
        Close a chunk when its uncompressed size reaches this many bytes.
    flush_interval_s : float
        Close and write a chunk at the latest this long (wall clock) after its first
        message.  Bounds what a SIGKILL loses.
    compression : {'zstd', 'lz4', ''}
        Chunk compression.
    min_free_bytes : int
        Refuse to start when the file system has less free space than this.
    fsync : bool
        ``os.fsync`` after each chunk (survives a power cut, not only a killed process).
    ros_distro : str
        Written into the rosbag2 metadata (default ``$ROS_DISTRO`` or ``kilted``).
    max_chunks_per_file : int
        A bag directory starts its next file (``<name>_1.mcap``, ...; each complete, with
        the schemas, channels and run description) after this many chunks, as rosbag2
        splits a bag: the writer keeps an index entry per chunk of the open file only, so
        its memory stays bounded (default 1200: 10 min at one chunk per 0.5 s).  A single
        ``.mcap`` file is never split.
    """

    def __init__(
        self,
        path: PathLike,
        definitions: Optional[MessageDefinitions] = None,
        *,
        chunk_size: int = 512 * 1024,
        flush_interval_s: float = 0.5,
        compression: str = 'zstd',
        min_free_bytes: int = 64 * 1024 * 1024,
        fsync: bool = False,
        ros_distro: Optional[str] = None,
        max_chunks_per_file: int = 1200,
    ):
        from mcap.writer import CompressionType

        kinds = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4, '': CompressionType.NONE}
        if compression not in kinds:
            raise ValueError(f"compression {compression!r} is not one of 'zstd', 'lz4', ''")
        if not flush_interval_s > 0:
            raise ValueError(f'flush_interval_s must be > 0, got {flush_interval_s!r}')
        target = Path(path)
        self.directory: Optional[Path] = None if target.suffix == '.mcap' else target
        self.path = target if self.directory is None else target / f'{target.name}_0.mcap'
        self.bag = target
        self.chunk_size = int(chunk_size)
        self.max_chunks_per_file = max(1, int(max_chunks_per_file))
        self._compression = kinds[compression]
        self.flush_interval_s = float(flush_interval_s)
        self.fsync = bool(fsync)
        self.ros_distro = ros_distro or os.environ.get('ROS_DISTRO', '') or 'kilted'
        self.definitions = definitions if definitions is not None else MessageDefinitions()
        self.custom_data: Dict[str, str] = {}
        self._check_destination(min_free_bytes)
        try:
            if self.directory is not None:
                self.directory.mkdir()
            self._file = open(self.path, 'xb')
        except FileExistsError:
            raise BagWriteError(f'bag {target} already exists; not overwriting it') from None
        except OSError as exc:
            raise BagWriteError(f'cannot create bag {target}: {exc.strerror or exc}') from exc
        self._closed = False
        self._schemas: Dict[str, int] = {}
        self._topics: Dict[str, _Topic] = {}
        self._count, self._start, self._end = 0, 0, 0
        self._pending_bytes, self._opened_at = 0, 0.0  # the chunk being filled
        self._run_info: Optional[Dict[str, str]] = None  # written before the next message
        self._own_run_infos = 0  # /sub/run_info messages written by us
        self.warnings: List[str] = []
        self._done_files: List[Tuple[str, int, int, int]] = []  # finished files of a directory
        self._run_record: Optional[Dict[str, str]] = None
        self._last_run_info: Optional[bytes] = None  # CDR of the last /sub/run_info written
        self._repeat_run_info: Optional[bytes] = None
        self._worker = _Uninterruptible()
        try:
            self._start_file()
        except BaseException:
            self._worker.stop()
            self._file.close()
            raise

    def _start_file(self) -> None:
        """Header and the (empty) rosbag2 record of the file just opened, as rosbag2 writes on
        open (the full one on close); a split's next file also repeats schemas, channels and
        the run description."""
        from mcap.writer import Writer

        self._writer = Writer(self._file, chunk_size=1 << 62, compression=self._compression)
        self._file_start, self._file_end, self._file_count, self._file_chunks = 0, 0, 0, 0
        with self._io():
            self._writer.start(profile='ros2', library=LIBRARY)
            self._writer.add_metadata(ROSBAG2_METADATA_NAME, {'serialized_metadata': _yaml(self._metadata())})
            schema_ids = {}
            for full_type in self._schemas:
                text = self.definitions.schema_text(full_type)
                schema_ids[full_type] = self._writer.register_schema(full_type, 'ros2msg', text.encode())
            for t in self._topics.values():  # in registration order: the channel ids stay
                cid = self._writer.register_channel(
                    t.name,
                    'cdr',
                    schema_ids[t.type_name],
                    {
                        'offered_qos_profiles': _yaml(t.qos_profiles) if t.qos_profiles else '',
                        'topic_type_hash': t.type_hash,
                    },
                )
                assert cid == t.channel_id
            if self._run_record is not None:
                self._writer.add_metadata(RUN_METADATA_NAME, self._run_record)
            # The last /sub/run_info (the graph's or ours) again before the next message, so
            # that every file of a split bag carries the run description.
            self._repeat_run_info = self._last_run_info
        self._sync()

    def _split(self) -> None:
        """Finish the current file of a bag directory and open ``<name>_<n+1>.mcap``."""
        with self._io():
            self._writer.add_metadata(ROSBAG2_METADATA_NAME, {'serialized_metadata': _yaml(self._metadata())})
            self._worker.call(self._writer.finish)
        self._sync()
        self._file.close()
        self._done_files.append(self._current_file())
        self.path = self.directory / f'{self.directory.name}_{len(self._done_files)}.mcap'
        try:
            self._file = open(self.path, 'xb')
        except OSError as exc:
            raise BagWriteError(f'cannot create {self.path}: {exc.strerror or exc}') from exc
        self._start_file()

    def _current_file(self) -> Tuple[str, int, int, int]:
        return (self.path.name, self._file_start, self._file_end, self._file_count)

    # ---------------------------------------------------------------- checks and I/O
    def _check_destination(self, min_free_bytes: int) -> None:
        directory = self.bag.parent if str(self.bag.parent) else Path('.')
        if not directory.is_dir():
            raise BagWriteError(f'bag directory {directory} does not exist')
        if not os.access(directory, os.W_OK | os.X_OK):
            raise BagWriteError(f'bag directory {directory} is not writable')
        if self.bag.exists():
            raise BagWriteError(f'bag {self.bag} already exists; not overwriting it')
        try:
            free = shutil.disk_usage(directory).free
        except OSError as exc:
            raise BagWriteError(f'cannot query free space of {directory}: {exc}') from exc
        if free < min_free_bytes:
            raise BagWriteError(
                f'bag directory {directory} has {free / 1e6:.1f} MB free, less '
                f'than the {min_free_bytes / 1e6:.1f} MB required to record'
            )

    def _io(self):
        return _WrapOSError(self.path)

    def _sync(self) -> None:
        with self._io():
            self._file.flush()
            if self.fsync:
                os.fsync(self._file.fileno())

    def _check_open(self) -> None:
        if self._closed:
            raise ValueError(f'bag {self.bag} is closed')

    # ---------------------------------------------------------------- public API
    @property
    def topics(self) -> Dict[str, str]:
        """``{topic: type}`` of the registered topics."""
        return {t.name: t.type_name for t in self._topics.values()}

    @property
    def message_count(self) -> int:
        return self._count

    @property
    def run_record(self) -> Optional[Dict[str, str]]:
        """The last run description given to :meth:`add_run_metadata` (strings), or None."""
        return None if self._run_record is None else dict(self._run_record)

    def has_topic(self, topic: str) -> bool:
        return topic in self._topics

    def add_topic(
        self,
        topic: str,
        type_name: str,
        qos_profiles: Sequence[Mapping[str, object]] = (),
        type_hash: Optional[str] = None,
    ) -> int:
        """Register a topic (its Schema and Channel); returns its channel id.

        ``qos_profiles`` are the publishers' offered profiles (:func:`qos_profile` maps).
        ``type_hash`` defaults to the installed type's hash.
        """
        self._check_open()
        if topic in self._topics:
            t = self._topics[topic]
            if t.type_name != '%s/msg/%s' % _split_type(type_name):
                raise ValueError(f'topic {topic} already registered with type {t.type_name}, not {type_name}')
            return t.channel_id
        full_type = '%s/msg/%s' % _split_type(type_name)
        text = self.definitions.schema_text(full_type) if full_type not in self._schemas else None
        if type_hash is None:
            type_hash = self.definitions.type_hash(full_type)
        profiles = [dict(p) for p in qos_profiles]
        with self._io():
            if text is not None:
                self._schemas[full_type] = self._writer.register_schema(full_type, 'ros2msg', text.encode())
            channel_id = self._writer.register_channel(
                topic,
                'cdr',
                self._schemas[full_type],
                {'offered_qos_profiles': _yaml(profiles) if profiles else '', 'topic_type_hash': type_hash or ''},
            )
            self._topics[topic] = _Topic(channel_id, topic, full_type, profiles, type_hash or '')
        return channel_id

    def add_run_metadata(
        self,
        scenario: str,
        speed_kt: float,
        parameters: Union[str, Mapping, None] = None,
        git_revision: Optional[str] = None,
        *,
        message: bool = True,
        **extra: str,
    ) -> None:
        """Write the run description: the ``sub_autopilot_run`` Metadata record (all values
        are strings) at once, and (``message``) a ``/sub/run_info`` message before the next
        message.

        ``parameters``: the run's parameters as YAML text or a mapping (dumped to YAML).
        ``git_revision``: default :func:`git_revision` of the source tree.  May be called
        again, e.g. with the parameters the nodes report once they are active: readers take
        the last record and the last ``/sub/run_info`` message.  ``message=False``: the
        caller writes ``/sub/run_info`` itself (the recorder records the graph's own,
        latched one), so the writer does not add a second one.
        """
        if parameters is None:
            params = ''
        elif isinstance(parameters, str):
            params = parameters
        else:
            params = yaml.safe_dump(_plain(parameters), sort_keys=True)
        record = {
            'scenario': str(scenario),
            'speed_kt': repr(float(speed_kt)),
            'parameters': params,
            'git_revision': git_revision if git_revision is not None else git_revision_of_source(),
        }
        record.update({str(k): str(v) for k, v in extra.items()})
        self.add_metadata(RUN_METADATA_NAME, record)
        self.custom_data.update({k: v for k, v in record.items() if k != 'parameters'})
        self._run_record = record
        self._run_info = record if message else None

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Write a Metadata record (string keys and values), at once."""
        self._check_open()
        if name == ROSBAG2_METADATA_NAME:
            raise ValueError("the 'rosbag2' metadata record is written by the writer itself")
        with self._io():
            self._writer.add_metadata(name, {str(k): str(v) for k, v in data.items()})
        self._sync()

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: Optional[int] = None) -> None:
        """Append one CDR message of a registered topic."""
        self._check_open()
        t = self._topics.get(topic)
        if t is None:
            raise KeyError(f'topic {topic} is not registered (call add_topic first)')
        log_time_ns = int(log_time_ns)
        if topic == RUN_INFO_TOPIC:
            self._last_run_info, self._repeat_run_info = bytes(data), None
        elif self._repeat_run_info is not None:
            repeat, self._repeat_run_info = self._repeat_run_info, None
            self._own_run_infos += 1  # a copy: does not count as the graph's own
            self.write(RUN_INFO_TOPIC, repeat, log_time_ns)
        if self._run_info is not None and topic != RUN_INFO_TOPIC:
            self._write_run_info(log_time_ns)
        t.count += 1
        with self._io():
            self._writer.add_message(
                t.channel_id,
                log_time_ns,
                bytes(data),
                log_time_ns if publish_time_ns is None else int(publish_time_ns),
                t.count,
            )
        if self._count == 0 or log_time_ns < self._start:
            self._start = log_time_ns
        self._end = max(self._end, log_time_ns) if self._count else log_time_ns
        self._count += 1
        if self._file_count == 0 or log_time_ns < self._file_start:
            self._file_start = log_time_ns
        self._file_end = max(self._file_end, log_time_ns) if self._file_count else log_time_ns
        self._file_count += 1
        if self._pending_bytes == 0:
            self._opened_at = time.monotonic()
        self._pending_bytes += len(data) + _MESSAGE_OVERHEAD
        if self._pending_bytes >= self.chunk_size or time.monotonic() - self._opened_at >= self.flush_interval_s:
            self.flush()

    def _write_run_info(self, log_time_ns: int) -> None:
        """The pending run description as a /sub/run_info message, stamped and logged with
        the next message's log time (unless the graph's own /sub/run_info is recorded)."""
        r, self._run_info = self._run_info, None
        recorded = self._topics.get(RUN_INFO_TOPIC)
        if recorded is not None and recorded.count > self._own_run_infos:
            return
        try:
            data = run_info_cdr(
                self.definitions,
                r['scenario'],
                float(r['speed_kt']),
                r['parameters'],
                r['git_revision'],
                stamp_ns=log_time_ns,
            )
            self.add_topic(RUN_INFO_TOPIC, RUN_INFO_TYPE, [RUN_INFO_QOS])
        except DefinitionNotFound as exc:
            self.warnings.append(f'{RUN_INFO_TOPIC} not written (only the {RUN_METADATA_NAME} record): {exc}')
            return
        self._own_run_infos += 1
        self.write(RUN_INFO_TOPIC, data, log_time_ns)

    def flush_if_due(self) -> bool:
        """Write the open chunk if it is older than ``flush_interval_s``; True if written."""
        if self._closed or self._pending_bytes == 0:
            return False
        if time.monotonic() - self._opened_at >= self.flush_interval_s:
            self.flush()
            return True
        return False

    def flush(self) -> None:
        """Close the open chunk (if any), write it with its message indexes, flush to the OS."""
        self._check_open()
        with self._io():
            self._worker.call(self._writer.flush)
        if self._pending_bytes:
            self._file_chunks += 1
        self._pending_bytes = 0
        self._sync()
        if self.directory is not None and self._file_chunks >= self.max_chunks_per_file:
            self._split()

    def close(self) -> None:
        """Write the last chunk, the final rosbag2 metadata, the summary and the footer
        (and ``metadata.yaml`` of a bag directory).  Idempotent."""
        if self._closed:
            return
        try:
            with self._io():
                self._worker.call(self._writer.flush)
                self._writer.add_metadata(ROSBAG2_METADATA_NAME, {'serialized_metadata': _yaml(self._metadata())})
                self._worker.call(self._writer.finish)
            self._sync()
        finally:
            self._closed = True
            self._worker.stop()
            self._file.close()
        if self.directory is not None:
            with self._io():
                (self.directory / 'metadata.yaml').write_text(self.metadata_yaml(), encoding='utf-8')

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _metadata(self) -> Dict[str, object]:
        topics = [(t.name, t.type_name, t.qos_profiles, t.type_hash, t.count) for t in self._topics.values()]
        return rosbag2_metadata(
            topics,
            self._start,
            self._end,
            self._count,
            self._done_files + [self._current_file()],
            self.custom_data,
            self.ros_distro,
        )

    def metadata_yaml(self) -> str:
        """``metadata.yaml`` text of a rosbag2 bag directory holding this file."""
        return _yaml({'rosbag2_bagfile_information': self._metadata()}) + '\n'


class _WrapOSError:
    """Context manager: an OSError while writing ``path`` becomes a BagWriteError."""

    def __init__(self, path):
        self.path = path

    def __enter__(self):
        return self

    def __exit__(self, typ, exc, tb):
        if exc is not None and isinstance(exc, OSError) and not isinstance(exc, BagWriteError):
            raise BagWriteError(f'writing {self.path} failed: {exc.strerror or exc}') from exc
        return False


class _Job:
    def __init__(self, fn):
        self.fn, self.out, self.err, self.done, self.queued = fn, None, None, threading.Event(), False


class _Uninterruptible:
    """Runs the mcap Writer's chunk flush and summary in a worker thread, so that a
    KeyboardInterrupt cannot cut them short.

    rclpy's SIGINT handler ends in Python's, which raises KeyboardInterrupt wherever the
    main thread is, e.g. inside the Writer between taking a chunk's data and resetting its
    message indexes; the summary written at close then indexes an empty chunk (seen: a
    recorder stopped with SIGINT under load left a complete file in which no reader found
    a message).  Python runs signal handlers in the main thread only: the worker finishes
    the call, and an interrupt that arrived meanwhile is raised after it.  The thread is
    started with the writer (not per call: an interrupt could cut Thread.start short).
    Used twice a second at most, not per message.
    """

    def __init__(self):
        self._jobs: 'queue.SimpleQueue[Optional[_Job]]' = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._serve, name='bagio-writer', daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        while True:
            job = self._jobs.get()
            if job is None:
                return
            if job.done.is_set():
                continue  # queued twice by an interrupted call(): run once
            try:
                job.out = job.fn()
            except BaseException as exc:  # noqa: BLE001  (raised again in call())
                job.err = exc
            finally:
                job.done.set()

    def call(self, fn):
        job, interrupt = _Job(fn), None
        # The handler may raise at any bytecode of the main thread: all of the hand-over
        # and the wait are inside the try, and a job queued twice runs once.
        while True:
            try:
                if not job.queued:
                    self._jobs.put(job)
                    job.queued = True
                while not job.done.is_set():
                    job.done.wait()
                break
            except BaseException as exc:  # noqa: BLE001  KeyboardInterrupt while waiting
                interrupt = exc
        if job.err is not None:
            raise job.err
        if interrupt is not None:
            raise interrupt
        return job.out

    def stop(self) -> None:
        self._jobs.put(None)


def _plain(obj):
    """Mapping/sequence/numpy values -> YAML-safe plain Python."""
    if isinstance(obj, Mapping):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if hasattr(obj, 'tolist'):
        return obj.tolist()
    if isinstance(obj, (str, int, float, bool)) or obj is None:
        return obj
    return str(obj)


# --------------------------------------------------------------------------- reading
def is_complete(path: PathLike) -> bool:
    """True if an MCAP file ends with a Footer and the closing magic (it was closed cleanly)."""
    try:
        size = os.path.getsize(path)
        if size < 2 * len(MAGIC) + 29:
            return False
        with open(path, 'rb') as f:
            f.seek(size - len(MAGIC) - 29)
            tail = f.read()
    except OSError:
        return False
    from mcap.opcode import Opcode

    return tail[-len(MAGIC) :] == MAGIC and tail[0] == Opcode.FOOTER


@dataclass
class _Cut:
    """Why linear reading of a file stopped early (None: it read to the footer)."""

    records: int
    error: Optional[BaseException] = None


def _records(path: PathLike, cut: _Cut) -> Iterator[object]:
    """Every complete record of an MCAP file in file order (chunks expanded, CRCs checked).

    The one tolerant MCAP reader: it stops at the first incomplete record; if the file's
    end is intact (a damaged file rather than a cut one) that is a :class:`BagCorrupt`, and
    so is a file that does not start with the MCAP magic.
    ``cut.records`` counts the records read, ``cut.error`` keeps what stopped the reading.
    """
    from mcap.stream_reader import StreamReader

    path = os.fspath(path)
    try:
        f = open(path, 'rb')
    except OSError as exc:
        raise BagCorrupt(f'{path}: cannot open: {exc.strerror or exc}') from exc
    with f:
        head = f.read(len(MAGIC))
        if len(head) < len(MAGIC) and MAGIC.startswith(head):
            cut.error = EOFError(f'{len(head)} bytes, too short to be an MCAP file')
            return
        if head != MAGIC:
            raise BagCorrupt(f'{path}: not an MCAP file (bad magic {head!r})')
        f.seek(0)
        try:
            for rec in StreamReader(f, validate_crcs=True).records:
                cut.records += 1
                yield rec
        except Exception as exc:  # noqa: BLE001  McapError, struct/EOF, zstd/lz4's own types
            if is_complete(path):
                raise BagCorrupt(
                    f'{path}: damaged record after {cut.records} complete records ({type(exc).__name__}: {exc})'
                ) from exc
            cut.error = exc


def iter_records(path: PathLike) -> Iterator[object]:
    """Every complete record of an MCAP file, in file order; a file that a killed writer
    left without summary or footer is read up to its last complete record."""
    yield from _records(path, _Cut(0))


@dataclass
class RawMessage:
    topic: str
    type_name: str
    schema: object
    channel: object
    message: object


def iter_messages(path: PathLike) -> Iterator[RawMessage]:
    """Messages of a complete or truncated MCAP file, in file order, with schema/channel."""
    from mcap.records import Channel, Message, Schema

    schemas: Dict[int, object] = {}
    channels: Dict[int, object] = {}
    for rec in iter_records(path):
        if isinstance(rec, Schema):
            schemas[rec.id] = rec
        elif isinstance(rec, Channel):
            channels[rec.id] = rec
        elif isinstance(rec, Message) and rec.channel_id in channels:
            ch = channels[rec.channel_id]
            sc = schemas.get(ch.schema_id)
            yield RawMessage(ch.topic, sc.name if sc else '', sc, ch, rec)


def read_metadata(path: PathLike) -> Dict[str, Dict[str, str]]:
    """``{name: metadata}`` of a bag's Metadata records (the last one of each name wins)."""
    return dict(scan(path, topics=()).metadata)


@dataclass
class BagContents:
    """What a scan of a bag found (raw, before conversion to a Run)."""

    path: str
    messages: dict = field(default_factory=dict)  # topic -> list of (log_time_ns, decoded)
    types: dict = field(default_factory=dict)  # topic -> type name (every topic)
    counts: dict = field(default_factory=dict)  # topic -> messages seen (every topic)
    metadata: dict = field(default_factory=dict)  # name -> dict (last record of each name)
    profile: str = ''
    library: str = ''
    storage: str = 'mcap'
    truncated: bool = False
    warnings: list = field(default_factory=list)

    def merge(self, other: 'BagContents') -> None:
        for topic, items in other.messages.items():
            self.messages.setdefault(topic, []).extend(items)
        for topic, n in other.counts.items():
            self.counts[topic] = self.counts.get(topic, 0) + n
        self.types.update({k: v for k, v in other.types.items() if k not in self.types})
        self.metadata.update(other.metadata)
        self.truncated |= other.truncated
        self.warnings.extend(other.warnings)


class _Decoders:
    """mcap-ros2-support decoders, one per (type, schema text)."""

    def __init__(self, path):
        from mcap_ros2.decoder import DecoderFactory

        self.path, self.factory, self.cache = path, DecoderFactory(), {}

    def get(self, key, topic, encoding, schema):
        if key not in self.cache:
            try:
                dec = self.factory.decoder_for(encoding, schema)
            except Exception as e:  # noqa: BLE001  schema text that mcap-ros2 cannot parse
                raise BagCorrupt(
                    f'{self.path}: topic {topic}: cannot parse schema {schema.name if schema else "?"}: {e}'
                ) from e
            if dec is None:
                raise BagCorrupt(
                    f'{self.path}: topic {topic}: no ROS 2 decoder for encoding '
                    f'{encoding!r} / schema {schema.encoding if schema else None!r}'
                )
            self.cache[key] = dec
        return self.cache[key]


def _decode(dec, path, topic, data, log_time):
    try:
        return dec(data)
    except Exception as e:  # noqa: BLE001
        raise BagCorrupt(f'{path}: topic {topic}: message at log time {log_time} ns does not decode: {e}') from e


def _scan_mcap(path: str, wanted) -> BagContents:
    from mcap.records import Channel, Footer, Header, Message, Metadata, Schema

    out = BagContents(path=path)
    schemas, channels = {}, {}
    decoders = _Decoders(path)
    footer = False
    cut = _Cut(0)
    for rec in _records(path, cut):
        if isinstance(rec, Header):
            out.profile, out.library = rec.profile, rec.library
        elif isinstance(rec, Schema):
            schemas[rec.id] = rec
        elif isinstance(rec, Channel):
            channels[rec.id] = rec
            sc = schemas.get(rec.schema_id)
            out.types[rec.topic] = sc.name if sc else ''
            out.counts.setdefault(rec.topic, 0)
        elif isinstance(rec, Message):
            ch = channels.get(rec.channel_id)
            if ch is None:
                raise BagCorrupt(f'{path}: message on unknown channel {rec.channel_id}')
            out.counts[ch.topic] = out.counts.get(ch.topic, 0) + 1
            if ch.topic in wanted:
                dec = decoders.get(ch.id, ch.topic, ch.message_encoding, schemas.get(ch.schema_id))
                out.messages.setdefault(ch.topic, []).append(
                    (rec.log_time, _decode(dec, path, ch.topic, rec.data, rec.log_time))
                )
        elif isinstance(rec, Metadata):
            out.metadata[rec.name] = dict(rec.metadata)
        elif isinstance(rec, Footer):
            footer = True
    if cut.error is not None and cut.records == 0:
        raise BagTruncated(
            f'{path}: truncated before the first complete record ({type(cut.error).__name__}: {cut.error})'
        )
    if cut.error is not None:
        out.truncated = True
        e = cut.error
        out.warnings.append(
            f'{path} is truncated (no footer: the recorder did not close it, e.g. it was '
            f'killed); read up to the last complete record ({cut.records} records, '
            f'{sum(len(v) for v in out.messages.values())} messages decoded; stopped at '
            f'{type(e).__name__}: {e})'
        )
    elif not footer:
        out.truncated = True
        out.warnings.append(f'{path} has no footer (truncated); all complete records read')
    return out


def _standard_definition(type_name: str) -> str:
    """``ros2msg`` text of a type from the installed packages, else rosbags' built-in store."""
    try:
        return MessageDefinitions().schema_text(type_name)
    except (DefinitionNotFound, ValueError):
        from rosbags.typesys import Stores, get_typestore

        try:
            return get_typestore(Stores.LATEST).generate_msgdef(type_name, ros_version=2)[0]
        except Exception as exc:  # noqa: BLE001
            raise DefinitionNotFound(
                f'no definition of {type_name}: the bag does not store it and '
                'it is neither installed nor a standard type'
            ) from exc


def _scan_rosbags(path: str, wanted) -> BagContents:
    """One sqlite3 (``.db3``) file, through rosbags; definitions stored in the file, else the
    installed ones, else rosbags' built-in standard types."""
    from mcap.records import Schema
    from rosbags.rosbag2 import Reader
    from rosbags.rosbag2.errors import ReaderError

    out = BagContents(path=path, storage='sqlite3')
    decoders = _Decoders(path)
    try:
        reader = Reader(Path(path))
        reader.open()
    except (ReaderError, OSError, KeyError, ValueError) as exc:
        raise BagCorrupt(f'{path}: not a readable rosbag2 bag ({type(exc).__name__}: {exc})') from exc
    try:
        schemas = {}
        for c in reader.connections:
            out.types.setdefault(c.topic, c.msgtype)
            out.counts.setdefault(c.topic, 0)
            if c.topic in wanted and c.id not in schemas:
                text = c.msgdef.data if c.msgdef and c.msgdef.data else None
                if text is None or getattr(c.msgdef.format, 'name', 'MSG') != 'MSG':
                    text = _standard_definition(c.msgtype)
                schemas[c.id] = Schema(id=c.id, name=c.msgtype, encoding='ros2msg', data=text.encode())
        try:
            for c, log_time, data in reader.messages():
                out.counts[c.topic] = out.counts.get(c.topic, 0) + 1
                if c.topic in wanted:
                    dec = decoders.get(c.id, c.topic, 'cdr', schemas[c.id])
                    out.messages.setdefault(c.topic, []).append((log_time, _decode(dec, path, c.topic, data, log_time)))
        except ReaderError as exc:
            raise BagCorrupt(f'{path}: {exc}') from exc
    finally:
        reader.close()
    return out


def bag_files(path: PathLike) -> Tuple[str, List[str]]:
    """``(storage, files)`` of a bag: a ``.mcap`` or ``.db3`` file, or a bag directory
    (``metadata.yaml``'s storage and files; without it, the ``.mcap``/``.db3`` files)."""
    p = Path(path)
    if not p.exists():
        raise BagCorrupt(f'{p}: no such bag (file or directory)')
    if p.is_file():
        return ('sqlite3' if p.suffix == '.db3' else 'mcap'), [str(p)]
    meta = p / 'metadata.yaml'
    if meta.is_file():
        try:
            info = yaml.safe_load(meta.read_text(encoding='utf-8'))['rosbag2_bagfile_information']
            storage = str(info['storage_identifier'])
            files = [str(p / Path(f).name) for f in info['relative_file_paths']]
        except (yaml.YAMLError, KeyError, TypeError) as exc:
            raise BagCorrupt(f'{meta}: not rosbag2 metadata ({type(exc).__name__}: {exc})') from exc
        if storage not in ('mcap', 'sqlite3'):
            raise BagCorrupt(f'{p}: storage {storage!r} is not supported (mcap, sqlite3)')
        missing = [f for f in files if not os.path.isfile(f)]
        if missing:
            raise BagCorrupt(f'{p}: metadata.yaml lists files that are missing: {", ".join(missing)}')
        return storage, files

    def split_order(f: Path):  # <name>_2 before <name>_10
        stem, _, n = f.stem.rpartition('_')
        return (stem, int(n)) if n.isdigit() else (f.stem, -1)

    for storage, suffix in (('mcap', '.mcap'), ('sqlite3', '.db3')):
        files = [str(f) for f in sorted((f for f in p.iterdir() if f.suffix == suffix), key=split_order)]
        if files:
            return storage, files
    raise BagCorrupt(f'{p}: a directory without metadata.yaml, .mcap or .db3 files (not a bag)')


def scan(path: PathLike, topics: Optional[Iterable[str]] = None) -> BagContents:
    """Read a bag (see :func:`bag_files`), decoding the messages of ``topics`` (default all).

    The files of a directory are read in turn (a split bag, or a killed recorder's
    directory without ``metadata.yaml``) and merged; ``.db3`` files through rosbags (each
    file on its own: rosbags' directory reader drops messages whose file's QoS records
    differ from ``metadata.yaml``'s, as in rosbag2's own test bags).
    """
    p = os.fspath(path)
    storage, files = bag_files(p)
    wanted = _All() if topics is None else set(topics)
    merged = None
    for f in files:
        bc = _scan_mcap(f, wanted) if storage == 'mcap' else _scan_rosbags(f, wanted)
        if merged is None:
            merged = bc
            merged.path = p
        else:
            merged.merge(bc)
    return merged


class _All:
    def __contains__(self, item) -> bool:
        return True


# --------------------------------------------------------------------------- recovery
def recover(src, dst: PathLike, definitions: Optional[MessageDefinitions] = None) -> int:
    """Rewrite the readable part of the MCAP file ``src`` (e.g. left by a killed recorder),
    or of the files of a split bag in order (a sequence of paths), as a complete bag ``dst``
    (file or directory, as :class:`BagWriter`); returns the message count.  Schemas are
    copied from ``src``; ``definitions`` (default: the installed ones) are only needed for
    the ``/sub/run_info`` message that a run record without it gets."""
    from mcap.records import Channel, Message, Metadata, Schema

    sources = [src] if isinstance(src, (str, os.PathLike)) else list(src)
    texts: Dict[str, str] = {}
    per_file = []
    for path in sources:
        records = list(iter_records(path))
        texts.update({r.name: r.data.decode('utf-8') for r in records if isinstance(r, Schema)})
        per_file.append(records)
    writer = BagWriter(dst, _SchemaTexts(texts, definitions or MessageDefinitions()), min_free_bytes=0)
    seen_metadata = set()
    try:
        for records in per_file:
            schemas = {r.id: r for r in records if isinstance(r, Schema)}
            channels: Dict[int, object] = {}
            for rec in records:
                if isinstance(rec, Channel):
                    channels[rec.id] = rec
                    if writer.has_topic(rec.topic):
                        continue  # a later file of a split bag repeats its channels
                    qos = rec.metadata.get('offered_qos_profiles', '')
                    writer.add_topic(
                        rec.topic,
                        schemas[rec.schema_id].name,
                        (yaml.safe_load(qos) if qos else None) or [],
                        type_hash=rec.metadata.get('topic_type_hash', ''),
                    )
                elif isinstance(rec, Metadata) and rec.name not in seen_metadata:
                    seen_metadata.add(rec.name)  # each file of a split bag repeats them
                    if rec.name == RUN_METADATA_NAME:
                        md = dict(rec.metadata)  # also gives the /sub/run_info message, if src lacks it
                        writer.add_run_metadata(
                            md.pop('scenario', ''),
                            float(md.pop('speed_kt', 0.0) or 0.0),
                            md.pop('parameters', ''),
                            md.pop('git_revision', 'unknown'),
                            **md,
                        )
                    elif rec.name != ROSBAG2_METADATA_NAME:
                        writer.add_metadata(rec.name, dict(rec.metadata))
                elif isinstance(rec, Message) and rec.channel_id in channels:
                    writer.write(channels[rec.channel_id].topic, rec.data, rec.log_time, rec.publish_time)
    finally:
        writer.close()
    return writer.message_count


def bag_is_complete(bag: PathLike) -> bool:
    """True if every file of the bag (a file, or a directory with its ``metadata.yaml``) was closed cleanly."""
    p = Path(bag)
    if p.is_dir() and not (p / 'metadata.yaml').is_file():
        return False
    try:
        storage, files = bag_files(p)
    except BagError:
        return False
    return storage != 'mcap' or (bool(files) and all(is_complete(f) for f in files))


def repair_bag(bag: PathLike, keep_dir: PathLike) -> Optional[int]:
    """Make the bag directory ``bag`` complete again when its writer died (no ``metadata.yaml``,
    or a file without summary and footer): its files are moved to ``keep_dir/<bag name>/``
    (kept as they were) and their readable part is rewritten as a complete bag at ``bag``
    (:func:`recover`; what ``ros2 bag reindex`` does for rosbag2).  Returns the message
    count of the rewritten bag, or None when the bag was complete (nothing done)."""
    p = Path(bag)
    if not p.is_dir() or bag_is_complete(p):
        return None
    keep = Path(keep_dir) / p.name
    keep.parent.mkdir(parents=True, exist_ok=True)
    if keep.exists():
        raise BagWriteError(f'cannot repair {p}: {keep} exists')
    os.replace(p, keep)
    _, files = bag_files(keep)
    try:
        return recover(files, p)
    except BaseException:
        if p.exists():
            shutil.rmtree(p, ignore_errors=True)
        os.replace(keep, p)  # as it was
        raise


# --------------------------------------------------------------------------- provenance
def git_revision(path: PathLike) -> str:
    """Commit hash of the work tree at ``path``, ``-dirty`` with uncommitted changes;
    ``'unknown'`` outside git."""
    try:
        rev = subprocess.run(['git', '-C', str(path), 'rev-parse', 'HEAD'], capture_output=True, text=True, timeout=10)
        if rev.returncode != 0:
            return 'unknown'
        status = subprocess.run(
            ['git', '-C', str(path), 'status', '--porcelain', '--untracked-files=no'],
            capture_output=True,
            text=True,
            timeout=10,
        )
        dirty = status.returncode == 0 and status.stdout.strip() != ''
        return rev.stdout.strip() + ('-dirty' if dirty else '')
    except (OSError, subprocess.SubprocessError):
        return 'unknown'


def git_revision_of_source() -> str:
    """Revision of the source tree this module was loaded from."""
    return git_revision(Path(__file__).resolve().parent.parent)
