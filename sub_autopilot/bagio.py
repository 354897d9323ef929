"""Write rosbag2-compatible MCAP files without ROS, safely against crashes.

:class:`BagWriter` writes the layout that rosbag2's MCAP storage plugin writes (and so
``ros2 bag info`` / ``ros2 bag play`` and Foxglove read): compare with the real files in
``shared/rosbag2-samples/``.

* Header profile ``ros2``.
* One Schema per message type: name ``pkg/msg/Type``, encoding ``ros2msg``, data = the
  type's ``.msg`` text followed, depth first and once each, by every nested non-primitive
  type as ``"\\n" + "=" * 80 + "\\nMSG: pkg/Type\\n" + text`` (the ``.msg`` files are read
  from ``share/<pkg>/msg/`` of the installed packages, see :class:`MessageDefinitions`).
* One Channel per topic: message encoding ``cdr``, metadata ``offered_qos_profiles``
  (YAML list of QoS maps, rosbag2 metadata version 9 spelling) and ``topic_type_hash``
  (``RIHS01_...``, from the installed ``share/<pkg>/msg/<Type>.json``).
* Messages: the CDR bytes exactly as received (an rclpy subscription with ``raw=True``),
  ``log_time`` = receive time, ``publish_time`` = send time, ``sequence`` = per-channel
  count from 1.
* A Metadata record ``rosbag2`` / ``serialized_metadata`` (BagMetadata YAML, version 9),
  written once at the start (empty, as rosbag2 does) and again at :meth:`BagWriter.close`;
  readers take the last one.
* A Metadata record ``sub_autopilot_run`` {scenario, speed_kt, parameters (YAML),
  git_revision}, written as soon as it is known (:meth:`BagWriter.add_run_metadata`).
* Summary section with Schemas, Channels, Statistics, Chunk and Metadata indexes and
  Summary Offsets, then the Footer.

Crash safety
------------
Messages go into chunks (zstd) of at most ``chunk_size`` bytes, and a chunk is closed,
written and handed to the operating system (``flush``) at the latest ``flush_interval_s``
(default 0.5 s, wall clock) after its first message: by the next :meth:`BagWriter.write`
or by :meth:`BagWriter.flush_if_due`, which the recorder calls from a 0.25 s wall-clock
timer.  A process killed with SIGKILL therefore loses at most the chunk being filled,
i.e. less than one second of data.  (The data is in the kernel's page cache, which a
SIGKILL does not lose; ``fsync=True`` also survives a power cut, at a cost per chunk.)
Schemas, channels and metadata are written outside chunks, immediately.

A killed recorder leaves a file without summary and footer.  What a reader must do:
read it *linearly* (the MCAP "non-seeking" way) and stop at the first incomplete record.
``mcap.reader.make_reader`` on such a file raises (it seeks to the missing footer), so
use :func:`iter_messages` here; or ``mcap.reader.NonSeekingReader(f, decoder_factories=
[mcap_ros2.decoder.DecoderFactory()]).iter_decoded_messages(log_time_order=False)`` and
catch ``mcap.exceptions.McapError`` at the end (with the default ``log_time_order=True``
it sorts everything first and so raises before yielding anything); or :func:`recover`
to rewrite the readable part into a complete file (``ros2 bag reindex`` is the rosbag2
equivalent).  :func:`is_complete` tells the two
cases apart.

Errors: an output directory that does not exist, is not writable or has less than
``min_free_bytes`` free, or an existing output file, raise :class:`BagWriteError` in
the constructor, before anything runs.
"""
from __future__ import annotations

import io
import json
import os
import shutil
import struct
import subprocess
import sys
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, Iterable, Iterator, List, Mapping, Optional, Sequence, Tuple, Union

import yaml
from mcap.data_stream import RecordBuilder
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Message,
    MessageIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

__all__ = [
    'BagWriteError', 'DefinitionNotFound', 'MessageDefinitions', 'BagWriter', 'qos_profile',
    'RUN_METADATA_NAME', 'ROSBAG2_METADATA_NAME', 'MAGIC', 'is_complete', 'iter_records',
    'iter_messages', 'read_metadata', 'recover', 'git_revision', 'RawMessage',
]

MAGIC = b'\x89MCAP0\r\n'
RUN_METADATA_NAME = 'sub_autopilot_run'
ROSBAG2_METADATA_NAME = 'rosbag2'
ROSBAG2_METADATA_VERSION = 9
LIBRARY = 'sub_autopilot.bagio'
SEPARATOR = '\n' + '=' * 80 + '\n'

# rmw's "infinite" duration as rosbag2 writes it.
_INFINITE = {'sec': 9223372036, 'nsec': 854775807}
_NO_TIME = 9223372036854775807  # rosbag2's starting_time of an empty bag

_PRIMITIVES = frozenset((
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring',
))


class BagWriteError(OSError):
    """The bag cannot be written (directory missing or unwritable, disk full, file exists)."""


class DefinitionNotFound(LookupError):
    """No ``.msg`` file for a message type in any of the searched prefixes."""


# --------------------------------------------------------------------------- schemas
def _split_type(type_name: str) -> Tuple[str, str]:
    """``'pkg/msg/Type'`` or ``'pkg/Type'`` -> ``('pkg', 'Type')``."""
    parts = type_name.strip().split('/')
    if len(parts) == 3 and parts[1] == 'msg':
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise ValueError(
        f"message type {type_name!r} is not of the form 'pkg/msg/Type' or 'pkg/Type'")


def _nested_types(text: str, package: str) -> List[str]:
    """Non-primitive field types of a ``.msg`` text, in order, as ``pkg/Type``."""
    out = []
    for raw in text.splitlines():
        line = raw.split('#', 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        if len(parts) < 2:
            continue
        ftype, rest = parts[0], ' '.join(parts[1:])
        if '=' in rest.split()[0] or (len(parts) > 2 and parts[2].startswith('=')):
            continue  # constant: always of a primitive type
        base = ftype.split('[', 1)[0]
        base = base.split('<=', 1)[0]
        if base in _PRIMITIVES:
            continue
        if '/' in base:
            pkg, name = _split_type(base)
        else:
            pkg, name = package, base
        out.append(f'{pkg}/{name}')
    return out


class MessageDefinitions:
    """Find ``.msg`` texts and type hashes of message types in installed packages.

    Parameters
    ----------
    prefixes : sequence of path, optional
        Install prefixes holding ``share/<pkg>/msg/<Type>.msg`` (and ``<Type>.json``,
        written by rosidl, with the type hash).  Default: the entries of
        ``AMENT_PREFIX_PATH``, then ``sys.prefix`` (where the ROS 2 pip wheels put
        ``share/``).
    extra : mapping, optional
        ``{'pkg/msg/Type': msg_text}`` used before the prefixes (for tests or types
        that are not installed).
    """

    def __init__(self, prefixes: Optional[Sequence[Union[str, os.PathLike]]] = None,
                 extra: Optional[Mapping[str, str]] = None):
        if prefixes is None:
            prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
            prefixes.append(sys.prefix)
        self.prefixes = [Path(p) for p in prefixes]
        self._extra = {}
        for k, v in (extra or {}).items():
            pkg, name = _split_type(k)
            self._extra[f'{pkg}/{name}'] = v
        self._text_cache: Dict[str, str] = {}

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
        if key in self._text_cache:
            return self._text_cache[key]
        if key in self._extra:
            text = self._extra[key]
        else:
            path = self._find(pkg, name, '.msg')
            if path is None:
                searched = ', '.join(str(p) for p in self.prefixes) or '(none)'
                raise DefinitionNotFound(
                    f'no definition of {pkg}/msg/{name}: share/{pkg}/msg/{name}.msg is in '
                    f'none of the prefixes {searched} (source the workspace: scripts/env.sh)')
            text = path.read_text(encoding='utf-8')
        self._text_cache[key] = text
        return text

    def schema_text(self, type_name: str) -> str:
        """The ``ros2msg`` schema of ``type_name``: its text and every nested type's."""
        pkg, name = _split_type(type_name)
        root = f'{pkg}/{name}'
        parts = [self.msg_text(root)]
        seen = {root}

        def visit(key: str) -> None:
            kpkg = key.split('/', 1)[0]
            for dep in _nested_types(self.msg_text(key), kpkg):
                if dep in seen:
                    continue
                seen.add(dep)
                parts.append(f'{SEPARATOR}MSG: {dep}\n{self.msg_text(dep)}')
                visit(dep)

        visit(root)
        return ''.join(parts)

    def type_hash(self, type_name: str) -> str:
        """``RIHS01_...`` hash of the type from its installed ``.json``, or '' if unknown."""
        pkg, name = _split_type(type_name)
        path = self._find(pkg, name, '.json')
        if path is None:
            return ''
        try:
            data = json.loads(path.read_text(encoding='utf-8'))
        except (OSError, ValueError):
            return ''
        for entry in data.get('type_hashes', []):
            if entry.get('type_name') == f'{pkg}/msg/{name}':
                return str(entry.get('hash_string', ''))
        return ''


# --------------------------------------------------------------------------- QoS
_HISTORY = {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'}
_RELIABILITY = {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown',
                4: 'best_available'}
_DURABILITY = {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown',
               4: 'best_available'}
_LIVELINESS = {0: 'system_default', 1: 'automatic', 3: 'manual_by_topic', 4: 'unknown',
               5: 'best_available'}


def _policy(value, table: Mapping[int, str], what: str) -> str:
    """A QoS policy as rosbag2 (metadata v9) spells it, from a name, an int or an enum."""
    if isinstance(value, str):
        v = value.lower()
        if v in table.values():
            return v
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
    if hasattr(value, 'nanoseconds'):  # rclpy.duration.Duration
        ns = int(value.nanoseconds)
    else:
        ns = int(round(float(value) * 1e9))
    if ns <= 0:
        # rclpy reports "unspecified" as 0; rosbag2 records the infinite duration.
        return dict(_INFINITE)
    return {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}


def qos_profile(reliability='reliable', durability='volatile', history='keep_last', depth=10,
                deadline=None, lifespan=None, liveliness='automatic',
                liveliness_lease_duration=None,
                avoid_ros_namespace_conventions=False) -> Dict[str, object]:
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


def _yaml(data) -> str:
    return yaml.safe_dump(data, default_flow_style=False, sort_keys=False).rstrip('\n')


# --------------------------------------------------------------------------- writer
@dataclass
class _Topic:
    channel_id: int
    name: str
    type_name: str
    qos_profiles: List[Dict[str, object]]
    type_hash: str
    count: int = 0


@dataclass
class _OpenChunk:
    buf: RecordBuilder = field(default_factory=RecordBuilder)
    indexes: Dict[int, List[Tuple[int, int]]] = field(default_factory=dict)
    start: int = 0
    end: int = 0
    n: int = 0
    opened_at: float = 0.0


class BagWriter:
    """Write one rosbag2-compatible MCAP file (see the module docstring).

    Parameters
    ----------
    path : path
        Output ``.mcap`` file; must not exist.  Its directory must exist and be writable.
    definitions : MessageDefinitions, optional
        Where the schemas come from (default: the installed packages).
    chunk_size : int
        Close a chunk when its uncompressed size reaches this many bytes.
    flush_interval_s : float
        Close and write a chunk at the latest this long (wall clock) after its first
        message.  Bounds what a SIGKILL loses.
    compression : {'zstd', 'lz4', ''}
        Chunk compression (rosbag2 and Foxglove read all three).
    min_free_bytes : int
        Refuse to start when the file system has less free space than this.
    fsync : bool
        ``os.fsync`` after each chunk (survives a power cut, not only a killed process).
    ros_distro : str
        Written into the rosbag2 metadata.
    """

    def __init__(self, path: Union[str, os.PathLike], definitions: Optional[MessageDefinitions] = None,
                 *, chunk_size: int = 512 * 1024, flush_interval_s: float = 0.5,
                 compression: str = 'zstd', min_free_bytes: int = 64 * 1024 * 1024,
                 fsync: bool = False, ros_distro: Optional[str] = None):
        self.path = Path(path)
        if compression not in ('zstd', 'lz4', ''):
            raise ValueError(f"compression {compression!r} is not one of 'zstd', 'lz4', ''")
        if not flush_interval_s > 0:
            raise ValueError(f'flush_interval_s must be > 0, got {flush_interval_s!r}')
        self._compress = _compressor(compression)
        self.compression = compression
        self.chunk_size = int(chunk_size)
        self.flush_interval_s = float(flush_interval_s)
        self.fsync = bool(fsync)
        self.ros_distro = ros_distro or os.environ.get('ROS_DISTRO', '') or 'kilted'
        self.definitions = definitions if definitions is not None else MessageDefinitions()
        self._check_destination(min_free_bytes)
        try:
            self._file = open(self.path, 'xb')
        except FileExistsError:
            raise BagWriteError(f'bag file {self.path} already exists; not overwriting it') from None
        except OSError as exc:
            raise BagWriteError(f'cannot create bag file {self.path}: {exc.strerror or exc}') from exc
        self._closed = False
        self._offset = 0
        self._schemas: Dict[str, Schema] = {}
        self._topics: Dict[str, _Topic] = {}
        self._channels: Dict[int, Channel] = {}
        self._chunk = _OpenChunk()
        self._chunk_indexes: List[ChunkIndex] = []
        self._metadata_indexes: List[MetadataIndex] = []
        self._metadata_count = 0
        self._stats = Statistics(attachment_count=0, channel_count=0, channel_message_counts={},
                                 chunk_count=0, message_count=0, message_end_time=0,
                                 message_start_time=0, metadata_count=0, schema_count=0)
        self.custom_data: Dict[str, str] = {}
        try:
            self._raw_write(MAGIC)
            b = RecordBuilder()
            Header(profile='ros2', library=LIBRARY).write(b)
            self._raw_write(b.end())
            # rosbag2 writes an (empty) metadata record on open and the full one on close.
            self._write_metadata(ROSBAG2_METADATA_NAME,
                                 {'serialized_metadata': self._serialized_metadata()})
            self._sync()
        except BaseException:
            self._file.close()
            raise

    # ---------------------------------------------------------------- checks
    def _check_destination(self, min_free_bytes: int) -> None:
        directory = self.path.parent if str(self.path.parent) else Path('.')
        if not directory.is_dir():
            raise BagWriteError(f'bag directory {directory} does not exist')
        if not os.access(directory, os.W_OK | os.X_OK):
            raise BagWriteError(f'bag directory {directory} is not writable')
        if self.path.exists():
            raise BagWriteError(f'bag file {self.path} already exists; not overwriting it')
        try:
            free = shutil.disk_usage(directory).free
        except OSError as exc:
            raise BagWriteError(f'cannot query free space of {directory}: {exc}') from exc
        if free < min_free_bytes:
            raise BagWriteError(
                f'bag directory {directory} has {free / 1e6:.1f} MB free, '
                f'less than the {min_free_bytes / 1e6:.1f} MB required to record')

    # ---------------------------------------------------------------- low level
    def _raw_write(self, data: bytes) -> None:
        try:
            self._file.write(data)
        except OSError as exc:
            raise BagWriteError(f'writing {self.path} failed: {exc.strerror or exc}') from exc
        self._offset += len(data)

    def _sync(self) -> None:
        try:
            self._file.flush()
            if self.fsync:
                os.fsync(self._file.fileno())
        except OSError as exc:
            raise BagWriteError(f'writing {self.path} failed: {exc.strerror or exc}') from exc

    def _write_metadata(self, name: str, data: Dict[str, str]) -> None:
        b = RecordBuilder()
        Metadata(name=name, metadata=dict(data)).write(b)
        rec = b.end()
        self._metadata_indexes.append(MetadataIndex(offset=self._offset, length=len(rec), name=name))
        self._raw_write(rec)
        self._metadata_count += 1

    # ---------------------------------------------------------------- public API
    @property
    def topics(self) -> Dict[str, str]:
        """``{topic: type}`` of the registered topics."""
        return {t.name: t.type_name for t in self._topics.values()}

    @property
    def message_count(self) -> int:
        return self._stats.message_count

    def has_topic(self, topic: str) -> bool:
        return topic in self._topics

    def add_topic(self, topic: str, type_name: str,
                  qos_profiles: Sequence[Mapping[str, object]] = (),
                  type_hash: Optional[str] = None) -> int:
        """Register a topic (Schema + Channel records, written at once); returns its channel id.

        ``qos_profiles`` are the publishers' offered profiles (:func:`qos_profile` maps).
        ``type_hash`` defaults to the installed type's hash.
        """
        self._check_open()
        if topic in self._topics:
            t = self._topics[topic]
            if t.type_name != type_name:
                raise ValueError(f'topic {topic} already registered with type {t.type_name}, not {type_name}')
            return t.channel_id
        pkg, name = _split_type(type_name)
        full_type = f'{pkg}/msg/{name}'
        b = RecordBuilder()
        if full_type not in self._schemas:
            schema = Schema(id=len(self._schemas) + 1, name=full_type, encoding='ros2msg',
                            data=self.definitions.schema_text(full_type).encode('utf-8'))
            self._schemas[full_type] = schema
            schema.write(b)
        if type_hash is None:
            type_hash = self.definitions.type_hash(full_type)
        profiles = [dict(p) for p in qos_profiles]
        channel = Channel(
            id=len(self._channels) + 1, topic=topic, message_encoding='cdr',
            schema_id=self._schemas[full_type].id,
            metadata={'offered_qos_profiles': _yaml(profiles) if profiles else '',
                      'topic_type_hash': type_hash or ''})
        channel.write(b)
        self._channels[channel.id] = channel
        self._topics[topic] = _Topic(channel.id, topic, full_type, profiles, type_hash or '')
        self._stats.channel_message_counts[channel.id] = 0
        self._raw_write(b.end())
        self._sync()
        return channel.id

    def add_run_metadata(self, scenario: str, speed_kt: float,
                         parameters: Union[str, Mapping, None] = None,
                         git_revision: Optional[str] = None, **extra: str) -> None:
        """Write the ``sub_autopilot_run`` Metadata record (all values are strings).

        ``parameters``: the run's parameters as a YAML string or a mapping (dumped to YAML).
        ``git_revision``: default :func:`git_revision` of the source tree.
        """
        self._check_open()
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
        self._write_metadata(RUN_METADATA_NAME, record)
        self.custom_data.update({k: v for k, v in record.items() if k != 'parameters'})
        self._sync()

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Write any other Metadata record (string keys and values)."""
        self._check_open()
        if name == ROSBAG2_METADATA_NAME:
            raise ValueError("the 'rosbag2' metadata record is written by the writer itself")
        self._write_metadata(name, {str(k): str(v) for k, v in data.items()})
        self._sync()

    def write(self, topic: str, data: bytes, log_time_ns: int,
              publish_time_ns: Optional[int] = None) -> None:
        """Append one CDR message of a registered topic."""
        self._check_open()
        t = self._topics.get(topic)
        if t is None:
            raise KeyError(f'topic {topic} is not registered (call add_topic first)')
        log_time_ns = int(log_time_ns)
        publish_time_ns = log_time_ns if publish_time_ns is None else int(publish_time_ns)
        t.count += 1
        ch = self._chunk
        if ch.n == 0:
            ch.opened_at = time.monotonic()
            ch.start = ch.end = log_time_ns
        else:
            if log_time_ns < ch.start:
                ch.start = log_time_ns
            if log_time_ns > ch.end:
                ch.end = log_time_ns
        ch.indexes.setdefault(t.channel_id, []).append((log_time_ns, ch.buf.count))
        Message(channel_id=t.channel_id, log_time=log_time_ns, data=bytes(data),
                publish_time=publish_time_ns, sequence=t.count).write(ch.buf)
        ch.n += 1
        st = self._stats
        if st.message_count == 0 or log_time_ns < st.message_start_time:
            st.message_start_time = log_time_ns
        if log_time_ns > st.message_end_time:
            st.message_end_time = log_time_ns
        st.message_count += 1
        st.channel_message_counts[t.channel_id] += 1
        if ch.buf.count >= self.chunk_size or time.monotonic() - ch.opened_at >= self.flush_interval_s:
            self.flush()

    def flush_if_due(self) -> bool:
        """Write the open chunk if it is older than ``flush_interval_s``; True if written."""
        if self._closed or self._chunk.n == 0:
            return False
        if time.monotonic() - self._chunk.opened_at >= self.flush_interval_s:
            self.flush()
            return True
        return False

    def flush(self) -> None:
        """Close the open chunk (if any), write it with its message indexes, flush to the OS."""
        self._check_open()
        ch = self._chunk
        if ch.n == 0:
            return
        raw = ch.buf.end()
        chunk = Chunk(compression=self.compression, data=self._compress(raw),
                      message_start_time=ch.start, message_end_time=ch.end,
                      uncompressed_crc=zlib.crc32(raw), uncompressed_size=len(raw))
        b = RecordBuilder()
        chunk.write(b)
        chunk_rec = b.end()
        chunk_start = self._offset
        index_offsets = {}
        pos = chunk_start + len(chunk_rec)
        for channel_id in sorted(ch.indexes):
            index_offsets[channel_id] = pos
            MessageIndex(channel_id=channel_id, records=ch.indexes[channel_id]).write(b)
            pos = chunk_start + len(chunk_rec) + b.count
        index_rec = b.end()
        self._raw_write(chunk_rec + index_rec)
        self._chunk_indexes.append(ChunkIndex(
            chunk_length=len(chunk_rec), chunk_start_offset=chunk_start,
            compression=self.compression, compressed_size=len(chunk.data),
            message_end_time=ch.end, message_index_length=len(index_rec),
            message_index_offsets=index_offsets, message_start_time=ch.start,
            uncompressed_size=len(raw)))
        self._stats.chunk_count += 1
        self._chunk = _OpenChunk()
        self._sync()

    def close(self) -> None:
        """Write the last chunk, the final rosbag2 metadata, the summary and the footer."""
        if self._closed:
            return
        try:
            self.flush()
            self._write_metadata(ROSBAG2_METADATA_NAME,
                                 {'serialized_metadata': self._serialized_metadata()})
            b = RecordBuilder()
            DataEnd(data_section_crc=0).write(b)
            self._raw_write(b.end())
            self._write_summary()
            self._sync()
        finally:
            self._closed = True
            self._file.close()

    def __enter__(self) -> 'BagWriter':
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _check_open(self) -> None:
        if self._closed:
            raise ValueError(f'bag {self.path} is closed')

    # ---------------------------------------------------------------- summary
    def _write_summary(self) -> None:
        summary_start = self._offset
        b = RecordBuilder()
        offsets: List[SummaryOffset] = []

        def group(opcode: int, records: Iterable) -> None:
            start = b.count
            n = 0
            for rec in records:
                rec.write(b)
                n += 1
            if n:
                offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                                             group_length=b.count - start))

        group(Opcode.SCHEMA, self._schemas.values())
        group(Opcode.CHANNEL, self._channels.values())
        self._stats.schema_count = len(self._schemas)
        self._stats.channel_count = len(self._channels)
        self._stats.metadata_count = self._metadata_count
        group(Opcode.STATISTICS, [self._stats])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        summary_offset_start = summary_start + b.count
        for off in offsets:
            off.write(b)
        summary = b.end()
        crc = zlib.crc32(summary)
        crc = zlib.crc32(struct.pack('<BQQQ', Opcode.FOOTER, 20, summary_start,
                                     summary_offset_start), crc)
        Footer(summary_start=summary_start, summary_offset_start=summary_offset_start,
               summary_crc=crc).write(b)
        self._raw_write(summary + b.end() + MAGIC)

    def _serialized_metadata(self) -> str:
        st = self._stats
        count = st.message_count
        start = st.message_start_time if count else _NO_TIME
        duration = (st.message_end_time - st.message_start_time) if count else 0
        topics = []
        for t in sorted(self._topics.values(), key=lambda t: t.name):
            topics.append({
                'topic_metadata': {
                    'name': t.name,
                    'type': t.type_name,
                    'serialization_format': 'cdr',
                    'offered_qos_profiles': t.qos_profiles,
                    'type_description_hash': t.type_hash,
                },
                'message_count': st.channel_message_counts.get(t.channel_id, 0),
            })
        meta = {
            'version': ROSBAG2_METADATA_VERSION,
            'storage_identifier': 'mcap',
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': count,
            'topics_with_message_count': topics,
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [self.path.name],
            'files': [{
                'path': self.path.name,
                'starting_time': {'nanoseconds_since_epoch': start},
                'duration': {'nanoseconds': duration},
                'message_count': count,
            }],
            'custom_data': dict(self.custom_data) or None,
            'ros_distro': self.ros_distro,
        }
        return _yaml(meta)

    def metadata_yaml(self) -> str:
        """``metadata.yaml`` text for a rosbag2 bag directory holding this file."""
        return _yaml({'rosbag2_bagfile_information': yaml.safe_load(self._serialized_metadata())}) + '\n'


def _compressor(name: str):
    if name == 'zstd':
        import zstandard
        return zstandard.ZstdCompressor(level=3).compress
    if name == 'lz4':
        import lz4.frame
        return lz4.frame.compress
    return bytes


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
def is_complete(path: Union[str, os.PathLike]) -> bool:
    """True if the file ends with a Footer and the closing magic (it was closed cleanly)."""
    with open(path, 'rb') as f:
        f.seek(0, io.SEEK_END)
        size = f.tell()
        if size < 2 * len(MAGIC) + 29:
            return False
        f.seek(size - len(MAGIC) - 29)
        tail = f.read()
    return tail[-len(MAGIC):] == MAGIC and tail[0] == Opcode.FOOTER


def iter_records(path: Union[str, os.PathLike]) -> Iterator[object]:
    """Every complete record of an MCAP file, in file order (chunks expanded).

    Works on a file that a killed writer left without summary or footer: iteration
    stops quietly at the first incomplete or damaged record.
    """
    from mcap.stream_reader import StreamReader
    with open(path, 'rb') as f:
        reader = StreamReader(f, skip_magic=False, emit_chunks=False)
        try:
            for record in reader.records:
                yield record
        except (McapError, EOFError, struct.error, ValueError, KeyError) as exc:
            _log_truncation(path, exc)
        except Exception as exc:  # zstd/lz4 errors on a half-written chunk
            if type(exc).__module__.split('.')[0] in ('zstandard', 'lz4', '_lz4', 'mcap'):
                _log_truncation(path, exc)
            else:
                raise


def _log_truncation(path, exc) -> None:
    # Kept as a function so that a caller can monkeypatch it to collect warnings.
    return None


@dataclass
class RawMessage:
    topic: str
    type_name: str
    schema: Schema
    channel: Channel
    message: Message


def iter_messages(path: Union[str, os.PathLike]) -> Iterator[RawMessage]:
    """Messages of a complete or truncated bag, in file order, with their schema/channel."""
    schemas: Dict[int, Schema] = {}
    channels: Dict[int, Channel] = {}
    for rec in iter_records(path):
        if isinstance(rec, Schema):
            schemas[rec.id] = rec
        elif isinstance(rec, Channel):
            channels[rec.id] = rec
        elif isinstance(rec, Message):
            ch = channels.get(rec.channel_id)
            if ch is None:
                continue
            sc = schemas.get(ch.schema_id)
            yield RawMessage(ch.topic, sc.name if sc else '', sc, ch, rec)


def read_metadata(path: Union[str, os.PathLike]) -> Dict[str, Dict[str, str]]:
    """``{name: metadata}`` of the Metadata records (the last one of each name wins)."""
    out: Dict[str, Dict[str, str]] = {}
    for rec in iter_records(path):
        if isinstance(rec, Metadata):
            out[rec.name] = dict(rec.metadata)
    return out


def recover(src: Union[str, os.PathLike], dst: Union[str, os.PathLike],
            definitions: Optional[MessageDefinitions] = None) -> int:
    """Rewrite the readable part of ``src`` (e.g. left by a killed recorder) as a complete
    bag ``dst`` with summary and fresh rosbag2 metadata; returns the message count.

    Schemas are copied from ``src``, so no installed definitions are needed.
    """
    schemas: Dict[int, Schema] = {}
    channels: Dict[int, Channel] = {}
    extra_meta: List[Metadata] = []
    texts: Dict[str, str] = {}
    records = list(iter_records(src))
    for rec in records:
        if isinstance(rec, Schema):
            schemas[rec.id] = rec
            texts[rec.name] = rec.data.decode('utf-8')
    writer = BagWriter(dst, definitions or _SchemaTexts(texts), min_free_bytes=0)
    try:
        for rec in records:
            if isinstance(rec, Channel):
                channels[rec.id] = rec
                sc = schemas[rec.schema_id]
                qos = rec.metadata.get('offered_qos_profiles', '')
                profiles = yaml.safe_load(qos) if qos else []
                writer.add_topic(rec.topic, sc.name, profiles or [],
                                 type_hash=rec.metadata.get('topic_type_hash', ''))
            elif isinstance(rec, Metadata) and rec.name != ROSBAG2_METADATA_NAME:
                extra_meta.append(rec)
                if rec.name == RUN_METADATA_NAME:
                    writer.custom_data.update({k: v for k, v in rec.metadata.items() if k != 'parameters'})
                writer._write_metadata(rec.name, dict(rec.metadata))
            elif isinstance(rec, Message) and rec.channel_id in channels:
                writer.write(channels[rec.channel_id].topic, rec.data, rec.log_time, rec.publish_time)
    finally:
        writer.close()
    return writer.message_count


class _SchemaTexts(MessageDefinitions):
    """Definitions taken verbatim from existing schemas (full text incl. nested types)."""

    def __init__(self, texts: Mapping[str, str]):
        super().__init__(prefixes=[])
        self._full = dict(texts)

    def schema_text(self, type_name: str) -> str:
        pkg, name = _split_type(type_name)
        return self._full[f'{pkg}/msg/{name}']

    def type_hash(self, type_name: str) -> str:
        return ''


# --------------------------------------------------------------------------- provenance
def git_revision(path: Union[str, os.PathLike]) -> str:
    """``git describe``-like revision of the work tree at ``path``: the commit hash, with
    ``-dirty`` when there are uncommitted changes; ``'unknown'`` outside git."""
    try:
        rev = subprocess.run(['git', '-C', str(path), 'rev-parse', 'HEAD'], capture_output=True,
                             text=True, timeout=10)
        if rev.returncode != 0:
            return 'unknown'
        status = subprocess.run(['git', '-C', str(path), 'status', '--porcelain',
                                 '--untracked-files=no'],
                                capture_output=True, text=True, timeout=10)
        dirty = status.returncode == 0 and status.stdout.strip() != ''
        return rev.stdout.strip() + ('-dirty' if dirty else '')
    except (OSError, subprocess.SubprocessError):
        return 'unknown'


def git_revision_of_source() -> str:
    """Revision of the source tree this module was loaded from."""
    return git_revision(Path(__file__).resolve().parent.parent)
