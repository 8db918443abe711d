"""The sample log of a tune (``samples.csv``, appended as samples finish) and its
manifest (``tune.json``: what the scores depend on besides the configuration)."""

from __future__ import annotations

import csv
import io
import json
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from spot_framework import strict_json
from spot_framework.datasets.mot import is_number
from spot_framework.errors import DataError, UsageError
from spot_framework.files import atomic_open, atomic_write
from spot_framework.methods import Method
from spot_framework.specs import split_names


class SampleLog:
    """``samples.csv``, appended row by row; rows already there are reused."""

    def __init__(self, path: Path, columns: Sequence[str]) -> None:
        self.path = path
        self.columns = list(columns)
        self.rows: dict[str, dict[str, Any]] = {}
        self.on_add: Callable[[], None] | None = None  # told of each new row, once written
        if path.is_file():
            with open(path, newline="", encoding="utf-8") as handle:
                text = handle.read()
            damaged = False
            reader = csv.DictReader(io.StringIO(text))
            if text and "key" not in (reader.fieldnames or []):  # e.g. a table's samples
                raise UsageError(
                    f"{path}: not the samples of a method's tune (no 'key' column). "
                    "Use another --out"
                )
            numbers = [c for c in objective_directions() if c in (reader.fieldnames or [])]
            for row in reader:
                # a run killed while appending leaves a short last line: drop it
                if None in row or any(row.get(c) in (None, "") for c in ("key", "seconds")):
                    damaged = True
                    continue
                for column in numbers:  # a hand-edited score would fail the summary later
                    if row[column] not in ("", None) and not is_number(row[column]):
                        raise DataError(
                            f"{path}, line {reader.line_num}, column {column!r}: "
                            f"{row[column]!r} is not a number. Correct it, or delete the "
                            "line to have that sample scored again"
                        )
                self.rows[row["key"]] = row
            if damaged or (text and not text.endswith("\n")):
                self._rewrite()
        else:
            with atomic_open(path, "w", newline="") as handle:
                csv.DictWriter(handle, fieldnames=self.columns).writeheader()

    def _rewrite(self) -> None:
        with atomic_open(self.path, "w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=self.columns, extrasaction="ignore")
            writer.writeheader()
            writer.writerows(self.rows.values())

    def add(self, row: dict[str, Any]) -> None:
        self.rows[row["key"]] = row
        with open(self.path, "a", newline="", encoding="utf-8") as handle:
            csv.DictWriter(handle, fieldnames=self.columns, extrasaction="ignore").writerow(row)
            handle.flush()
        if self.on_add is not None:
            self.on_add()


def objective_directions() -> dict[str, str]:
    """Objectives a method can be tuned for (columns of ``samples.csv``) and their
    sense: the metric table's ``objective`` metrics (precision, recall, f1, tp, fp,
    fn, seconds, then any a plugin registered)."""
    from spot_framework.scoring.families import metric_table

    return dict(metric_table().objectives())


def sample_columns(knobs: Sequence[str]) -> list[str]:
    """The columns of a tune's ``samples.csv``: its key, the sequence, the knobs, then
    every objective."""
    return ["key", "sequence", *knobs, *objective_directions()]


def parse_objectives(text: str | Sequence[str]) -> list[str]:
    """``precision,recall`` and the like: two or more known, distinct objectives."""
    names = split_names(text) if isinstance(text, str) else [n for n in text if n]
    known = objective_directions()
    unknown = [n for n in names if n not in known]
    if unknown:
        raise UsageError(
            f"--objectives: unknown {', '.join(unknown)}; choose from {', '.join(known)}"
        )
    if len(names) < 2 or len(set(names)) != len(names):
        raise UsageError(f"--objectives needs two or more distinct objectives, got {text!r}")
    return names


class Manifest:
    """``tune.json``: what the scores in a folder's ``samples.csv`` depend on besides
    the configuration: the package version, the method's stages and their fixed
    settings, the protocol, the dataset spec each sequence came from, and how the costs
    were timed.

    A rerun in the same folder reuses the scores only when these agree. When one does
    not, it is refused with a usage error that says what differs (before, a tune on
    ``synthetic-viso:frames=30`` in a folder of ``frames=8`` samples reported the old
    scores as its own). The strategy, seed, budget and objectives may change: they
    choose among the configurations, they do not change a configuration's scores.
    """

    def __init__(
        self,
        out: Path,
        method: Method,
        scoring: tuple[str, float | None],
        alone: bool,
        rows: int,
    ) -> None:
        self.path = out / "tune.json"
        self.out = out
        self.seen: set[str] = set()  # the sequences of this run
        self.alone = alone
        stages = method.resolved_spec().model_dump(mode="json")["stages"]
        for knob in method.spec.space:  # every sample sets these itself
            kind, _, field_name = knob.partition(".")
            stages.get(kind, {}).get("config", {}).pop(field_name, None)
        from spot_framework import SCORING_VERSION, __version__

        self.data: dict[str, Any] = {
            "version": __version__,
            "scoring_version": SCORING_VERSION,
            "method": method.name,
            "stages": stages,
            "protocol": scoring[0],
            "max_size": scoring[1],  # None: each sequence's own
            "timing": "alone" if alone else "shared",
            "sequences": {},
        }
        if self.path.is_file():
            try:
                earlier = json.loads(self.path.read_text(encoding="utf-8"))
            except (UnicodeDecodeError, json.JSONDecodeError) as error:
                raise DataError(f"{self.path}: not a tune manifest ({error})") from None
            self._compare(earlier, alone, rows)
            self.data["sequences"] = dict(earlier.get("sequences", {}))
        elif rows:
            import warnings

            warnings.warn(
                f"{out / 'samples.csv'} has no tune.json beside it (an earlier version "
                "wrote it): its scores are reused unchecked",
                stacklevel=3,
            )
        self._write()

    def _compare(self, earlier: dict[str, Any], alone: bool, rows: int) -> None:
        def refuse(what: str) -> None:
            raise UsageError(
                f"--out {self.out} holds the samples of another tune: {what}. Use another "
                "--out (its samples.csv is kept as it is)"
            )

        if earlier.get("version", self.data["version"]) != self.data["version"]:
            refuse(  # as a run's cells are recomputed by another version (their keys)
                f"scored by spot-framework {earlier.get('version')}, this is {self.data['version']}"
            )
        if earlier.get("scoring_version", 1) != self.data["scoring_version"]:
            refuse(
                f"scored under scoring version {earlier.get('scoring_version', 1)}, "
                f"this is {self.data['scoring_version']}"
            )
        if earlier.get("stages") != self.data["stages"]:
            names = f"method {earlier.get('method')!r} there, {self.data['method']!r} here"
            refuse(f"{names}; {_first_difference(earlier.get('stages'), self.data['stages'])}")
        if earlier.get("protocol") != self.data["protocol"]:
            refuse(f"protocol {earlier.get('protocol')!r} there, {self.data['protocol']!r} here")
        if earlier.get("max_size") != self.data["max_size"]:
            refuse(
                f"--max-size {earlier.get('max_size')} there, {self.data['max_size']} here "
                "(None: each sequence's own)"
            )
        if alone and rows and earlier.get("timing") != "alone":
            refuse(
                "its costs were timed in shared-work batches, and the seconds objective "
                "needs each configuration timed alone"
            )
        # the folder's timing changes only when a sample timed another way is added
        self.data["timing"] = earlier.get("timing", "shared") if rows else self.data["timing"]

    def scored(self) -> None:
        """A sample was added: one timed in a shared batch makes the folder's costs
        shared-work costs."""
        if not self.alone and self.data["timing"] == "alone":
            self.data["timing"] = "shared"
            self._write()

    def sequence(self, name: str, spec: str) -> None:
        """Before a sequence is scored: it must come from the same dataset spec."""
        known = self.data["sequences"].get(name)
        if known is not None and known != spec and name in self.seen:
            raise UsageError(
                f"two datasets give a sequence named {name!r} ({known!r} and {spec!r}): "
                "their samples would share keys. Tune them with separate --out folders"
            )
        self.seen.add(name)
        if known is not None and known != spec:
            raise UsageError(
                f"--out {self.out} holds the samples of another tune: sequence {name!r} "
                f"came from {known!r} there, from {spec!r} here. Use another --out (its "
                "samples.csv is kept as it is)"
            )
        if known is None:
            self.data["sequences"][name] = spec
            self._write()

    def _write(self) -> None:
        atomic_write(self.path, strict_json.dumps(self.data, indent=2) + "\n")


def _first_difference(there: Any, here: dict[str, Any]) -> str:
    """The first stage, or stage setting, in which two manifests' stages differ."""
    there = there if isinstance(there, dict) else {}
    for kind in sorted(set(there) | set(here)):
        old, new = there.get(kind) or {}, here.get(kind) or {}
        if old.get("use") != new.get("use"):
            return f"{kind}: {old.get('use')} there, {new.get('use')} here"
        old_config, new_config = old.get("config") or {}, new.get("config") or {}
        for name in sorted(set(old_config) | set(new_config)):
            if old_config.get(name) != new_config.get(name):
                return (
                    f"{kind}.{name}: {old_config.get(name)!r} there, {new_config.get(name)!r} here"
                )
    return "their stages differ"


def config_key(sequence: str, config: Mapping[str, Any]) -> str:
    return json.dumps([sequence, dict(config)], sort_keys=True)
