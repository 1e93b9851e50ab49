"""A run as an MCAP log: JSON messages with JSON schemas, readable by Foxglove and ``mcap``.

The file holds a ``/config`` channel (one message at t = 0: scenario, seed and config), one
channel per topic of :attr:`RunResult.topics` (or a single ``/run`` channel carrying every
series), and a ``/metrics`` channel (one message at the last sample time). Every sample is
one message ``{"t": seconds, "<series>": number or list of numbers, ...}`` with log and
publish time ``round(t·1e9)`` [ns]. Values that JSON cannot hold (NaN, ±inf) are written as
``null``. Each field's unit is stated in its schema ``description`` as ``"name [unit]"``.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from lagless.errors import ConfigError, DecodeError
from lagless.results import RunResult, jsonable

__all__ = ["read_mcap", "write_mcap"]

CONFIG_TOPIC = "/config"
METRICS_TOPIC = "/metrics"
DEFAULT_TOPIC = "/run"
_TIME_FIELD = "t"
_ENCODER = json.JSONEncoder(separators=(",", ":"), allow_nan=False)
_LOOSE_ENCODER = json.JSONEncoder(separators=(",", ":"), allow_nan=False, default=str)
_JSON_TYPES = {bool: "boolean", int: "integer", float: "number", str: "string"}


def write_mcap(result: RunResult, path: str | Path) -> Path:
    """Write ``result`` as an MCAP file at ``path`` (parent folders are created).

    Config and metric values that JSON cannot hold are written as ``str(value)``, and
    non-finite numbers as ``null``. Everything is checked before the file is opened.
    Returns ``path``. Raises :class:`ConfigError` where a topic names an unknown series, a
    series is named ``"t"``, a topic is ``/config`` or ``/metrics``, or a sample time is
    negative or not finite.
    """
    path = Path(path)
    topics = _topics(result)
    time = np.asarray(result.time, dtype=np.float64)
    if time.size and not (np.all(np.isfinite(time)) and time.min() >= 0.0):
        raise ConfigError("sample times must be finite and >= 0 s to be logged as MCAP")
    stamps: list[int] = np.rint(time * 1e9).astype(np.int64).tolist()
    end_stamp = stamps[-1] if stamps else 0
    times = [repr(t) for t in time.tolist()]
    samples: list[tuple[str, dict[str, Any], Iterator[bytes]]] = []
    for topic, names in topics.items():
        columns = {name: _column(result.series[name]) for name in names}
        samples.append((topic, _sample_schema(topic, result, columns), _messages(times, columns)))
    config = {"scenario": result.scenario, "seed": result.seed, "config": jsonable(result.config)}
    metrics = jsonable(result.metrics)

    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("wb") as stream:
        writer = Writer(stream, compression=CompressionType.ZSTD)
        writer.start(profile="", library="lagless")
        config_id = _channel(writer, CONFIG_TOPIC, _object_schema(config, "the run's setup"))
        writer.add_message(config_id, 0, _LOOSE_ENCODER.encode(config).encode(), 0)
        channels = [(_channel(writer, topic, schema), rows) for topic, schema, rows in samples]
        for stamp in stamps:
            for channel_id, messages in channels:
                writer.add_message(channel_id, stamp, next(messages), stamp)
        metrics_id = _channel(writer, METRICS_TOPIC, _object_schema(metrics, "run metrics"))
        metrics_data = _LOOSE_ENCODER.encode(metrics).encode()
        writer.add_message(metrics_id, end_stamp, metrics_data, end_stamp)
        writer.finish()  # type: ignore[no-untyped-call]
    return path


def read_mcap(path: str | Path) -> dict[str, list[dict[str, Any]]]:
    """Every channel of the MCAP file at ``path`` → its decoded JSON messages in time order.

    Channels without messages map to an empty list. Raises :class:`DecodeError` where the
    file is not a readable MCAP file or a message is not a JSON object; a missing file
    raises :class:`FileNotFoundError` as usual.
    """
    path = Path(path)
    with path.open("rb") as stream:
        try:
            return _read_stream(stream, path.name)
        except DecodeError:
            raise
        except Exception as exc:  # the MCAP and compression libraries raise many kinds
            detail = " ".join(str(exc).split()) or type(exc).__name__
            raise DecodeError(f"{path.name}: not a readable MCAP file ({detail})") from exc


def _read_stream(stream: BinaryIO, name: str) -> dict[str, list[dict[str, Any]]]:
    """The decoded messages of every channel of the MCAP data in ``stream``."""
    out: dict[str, list[dict[str, Any]]] = {}
    reader = make_reader(stream)
    summary = reader.get_summary()
    if summary is not None:
        for channel in summary.channels.values():
            out.setdefault(channel.topic, [])
    for _schema, channel, message in reader.iter_messages(log_time_order=True):
        if channel.message_encoding != "json":
            raise DecodeError(
                f"{name}: channel {channel.topic!r} has message encoding "
                f"{channel.message_encoding!r}, not 'json'"
            )
        decoded = json.loads(message.data)
        if not isinstance(decoded, dict):
            raise DecodeError(f"{name}: a message on {channel.topic!r} is not a JSON object")
        out.setdefault(channel.topic, []).append(decoded)
    return out


def _topics(result: RunResult) -> dict[str, tuple[str, ...]]:
    """The sample channels and their series, checked against ``result.series``."""
    if not result.topics:
        topics = {DEFAULT_TOPIC: tuple(result.series)}
    else:
        topics = dict(result.topics)
    available = ", ".join(sorted(result.series)) or "none"
    for topic, names in topics.items():
        if topic in (CONFIG_TOPIC, METRICS_TOPIC):
            raise ConfigError(f"topic {topic!r} is reserved for the run's {topic[1:]}")
        for name in names:
            if name not in result.series:
                raise ConfigError(f"topic {topic!r} names unknown series {name!r}; available: {available}")
            if name == _TIME_FIELD:
                raise ConfigError(f"a logged series may not be named {_TIME_FIELD!r}")
    return topics


def _column(values: np.ndarray) -> tuple[list[str], dict[str, Any]]:
    """A series as one JSON text per sample (non-finite → ``null``) and its schema type.

    Finite floats and integers are rendered with ``repr``, which for Python ``float``,
    ``int`` and lists of them is valid JSON and the same shortest round-trip digits that
    :mod:`json` writes; that is several times faster than encoding each sample.
    """
    array = np.asarray(values)
    if array.ndim not in (1, 2):
        raise ConfigError(f"series must have shape (N,) or (N, k), not {array.shape}")
    render: Callable[[Any], str] = repr
    if array.dtype.kind == "b":
        item: dict[str, Any] = {"type": "boolean"}
        render = _ENCODER.encode
    elif array.dtype.kind in "iu":
        item = {"type": "integer"}
    else:
        try:
            array = array.astype(np.float64)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"series of dtype {array.dtype} cannot be logged") from exc
        finite = np.isfinite(array)
        if finite.all():
            item = {"type": "number"}
        else:
            item = {"type": ["number", "null"]}
            boxed = array.astype(object)
            boxed[~finite] = None
            array = boxed
            render = _ENCODER.encode
    texts = [render(row) for row in array.tolist()]
    if array.ndim == 2:
        width = array.shape[1]
        item = {"type": "array", "items": item, "minItems": width, "maxItems": width}
    return texts, item


def _messages(times: list[str], columns: dict[str, tuple[list[str], dict[str, Any]]]) -> Iterator[bytes]:
    """One encoded message per sample: ``{"t": ..., "<series>": ...}``."""
    fields = (_TIME_FIELD, *columns)
    template = "{" + ",".join(json.dumps(k).replace("%", "%%") + ":%s" for k in fields) + "}"
    for values in zip(times, *(texts for texts, _ in columns.values()), strict=True):
        yield (template % values).encode()


def _sample_schema(
    topic: str, result: RunResult, columns: dict[str, tuple[list[str], dict[str, Any]]]
) -> dict[str, Any]:
    """The JSON schema of one sample channel, with each field's unit."""
    properties: dict[str, Any] = {_TIME_FIELD: {"type": "number", "description": "time [s]"}}
    for name, (_, item) in columns.items():
        unit = result.units.get(name, "")
        description = f"{name} [{unit}]" if unit else name
        properties[name] = {**item, "description": description}
    return {
        "title": topic.strip("/") or topic,
        "description": f"samples of scenario {result.scenario!r}",
        "type": "object",
        "properties": properties,
        "required": list(properties),
    }


def _object_schema(value: dict[str, Any], description: str) -> dict[str, Any]:
    """A JSON schema for a plain JSON object, typed one level deep."""
    properties: dict[str, Any] = {}
    for key, item in value.items():
        if item is None:
            properties[key] = {"type": "null"}
        elif isinstance(item, dict):
            properties[key] = {"type": "object"}
        elif isinstance(item, list):
            properties[key] = {"type": "array"}
        else:
            json_type = _JSON_TYPES.get(type(item), "string")
            properties[key] = {"type": json_type}
    return {"description": description, "type": "object", "properties": properties}


def _channel(writer: Writer, topic: str, schema: dict[str, Any]) -> int:
    """Register ``schema`` and a JSON channel on ``topic``; return the channel id."""
    schema_id = writer.register_schema(
        name=topic.strip("/") or topic,
        encoding="jsonschema",
        data=json.dumps(schema).encode(),
    )
    channel_id: int = writer.register_channel(topic=topic, message_encoding="json", schema_id=schema_id)
    return channel_id
