"""Build the real development set: 17 real videos with hand-drawn masks, in one tree.

The development set is three complete or partial CDnet 2014 videos and SBI2015's 14
sequences, read from the git repositories that publish them (fetched by the user;
no frame is committed here)::

    python benchmarks/make_dev_set.py --out /data/devset \\
        --cdnet-git /path/to/mcv-m6-2018-team8/.git \\
        --sbi-git /path/to/FgSegNet/.git

writes CDnet's layout, a category per source::

    OUT/baseline/highway/{input,groundtruth,ROI.bmp,temporalROI.txt}
    OUT/cameraJitter/traffic/...
    OUT/dynamicBackground/fall/...       frames 1-1,600 of 4,000
    OUT/sbi2015/<Board, CAVIAR1, ...>/   numbered from 0, as SBI2015 numbers them
    OUT/MANIFEST.json, OUT/MANIFEST.md   where each video came from

Each video's folder is taken as its repository holds it (``git archive`` of the
pinned commit, nothing converted), so ``spot-bench run --datasets cdnet:OUT`` reads
exactly the published files. ``--check`` only verifies an existing tree against the
manifest (every file there, the counts as recorded).

Reserved for reporting, and never written here: every other folder of FgSegNet's
repository and every CDnet video not in the table below.
"""

from __future__ import annotations

import argparse
import io
import json
import subprocess
import sys
import tarfile
from dataclasses import dataclass
from pathlib import Path

CDNET_REPO = "mcv-m6-video/mcv-m6-2018-team8"
CDNET_COMMIT = "7474522b38f9da1552889b8aef1be0603c8942dc"
SBI_REPO = "lim-anggun/FgSegNet"
SBI_COMMIT = "7aa31e2eba2bbe29f4725c040288e0090c453316"

CDNET_NOTE = (
    "CDnet 2014 (changedetection.net; Wang, Jodoin, Porikli, Konrad, Benezeth and "
    "Ishwar, CVPR Workshops 2014): free for research, cite the paper. The copy is "
    "the one the repository's authors committed (its own code MIT)."
)
SBI_NOTE = (
    "SBI2015 (Scene Background Initialization; Maddalena and Petrosino, ICIAP 2015 "
    "workshops), with the foreground masks FgSegNet's authors distribute (Lim and "
    "Keles, Pattern Recognition Letters 2018; the repository's licence: all rights "
    "reserved, research use): cite both."
)

SBI_SEQUENCES = (
    "Board",
    "CAVIAR1",
    "CAVIAR2",
    "CaVignal",
    "Candela_m1.10",
    "Foliage",
    "HallAndMonitor",
    "HighwayI",
    "HighwayII",
    "HumanBody2",
    "IBMtest2",
    "PeopleAndFoliage",
    "Snellen",
    "Toscana",
)


@dataclass(frozen=True)
class Video:
    """One video of the development set: where it comes from and where it goes."""

    category: str
    name: str
    repository: str
    commit: str
    path: str
    note: str
    remark: str = ""


VIDEOS = (
    Video(
        "baseline",
        "highway",
        CDNET_REPO,
        CDNET_COMMIT,
        "databases/changedetection/highway",
        CDNET_NOTE,
        "complete",
    ),
    Video(
        "cameraJitter",
        "traffic",
        CDNET_REPO,
        CDNET_COMMIT,
        "databases/traffic",
        CDNET_NOTE,
        "complete; its ROI.bmp is 352 px wide for 320 px frames, as in CDnet's archive",
    ),
    Video(
        "dynamicBackground",
        "fall",
        CDNET_REPO,
        CDNET_COMMIT,
        "databases/fall",
        CDNET_NOTE,
        "frames 1-1,600 of 4,000; temporal ROI 1000-4000, so frames 1000-1600 are scored",
    ),
    *(
        Video("sbi2015", name, SBI_REPO, SBI_COMMIT, f"SBI2015_dataset/{name}", SBI_NOTE)
        for name in SBI_SEQUENCES
    ),
)


def _archive(git_dir: Path, commit: str, path: str) -> tarfile.TarFile:
    """The tree at ``path`` of ``commit``, as an in-memory tar (git archive)."""
    try:
        data = subprocess.run(
            ["git", f"--git-dir={git_dir}", "archive", "--format=tar", commit, path],
            check=True,
            capture_output=True,
        ).stdout
    except subprocess.CalledProcessError as error:
        message = error.stderr.decode(errors="replace").strip()
        raise SystemExit(f"{git_dir}: cannot read {path} at {commit[:7]}: {message}") from None
    return tarfile.open(fileobj=io.BytesIO(data))


def _counts(folder: Path) -> dict[str, int]:
    return {
        sub: sum(1 for p in (folder / sub).iterdir() if p.is_file())
        for sub in ("input", "groundtruth")
        if (folder / sub).is_dir()
    }


def write_video(video: Video, git_dir: Path, out: Path) -> dict[str, object]:
    """Extract one video into ``out/<category>/<name>`` (replacing a partial copy)."""
    target = out / video.category / video.name
    if target.exists():
        import shutil

        shutil.rmtree(target)
    target.mkdir(parents=True)
    prefix = video.path.rstrip("/") + "/"
    with _archive(git_dir, video.commit, video.path) as tar:
        for member in tar.getmembers():
            if not member.isfile() or not member.name.startswith(prefix):
                continue
            relative = member.name[len(prefix) :]
            if relative.split("/")[0] not in ("input", "groundtruth") and "/" in relative:
                continue  # a folder of the repository's own (highway's results/)
            destination = target / relative
            destination.parent.mkdir(parents=True, exist_ok=True)
            source = tar.extractfile(member)
            assert source is not None
            destination.write_bytes(source.read())
    counts = _counts(target)
    if not counts.get("input") or not counts.get("groundtruth"):
        raise SystemExit(f"{video.repository}:{video.path}: no input/ or groundtruth/ there")
    return {
        "category": video.category,
        "video": video.name,
        "repository": video.repository,
        "commit": video.commit,
        "path": video.path,
        "frames": counts["input"],
        "masks": counts["groundtruth"],
        "licence": video.note,
        "remark": video.remark,
    }


def write_manifest(out: Path, rows: list[dict[str, object]]) -> None:
    (out / "MANIFEST.json").write_text(json.dumps(rows, indent=2) + "\n", encoding="utf-8")
    lines = [
        "# The development set",
        "",
        "Built by `benchmarks/make_dev_set.py`; read it with `cdnet:" + str(out) + "`.",
        "",
        "| category | video | frames | masks | repository | commit | path | remark |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for row in rows:
        lines.append(
            "| {category} | {video} | {frames} | {masks} | {repository} | {short} | "
            "{path} | {remark} |".format(short=str(row["commit"])[:7], **row)
        )
    lines += ["", "Licences:", ""]
    for note in dict.fromkeys(str(row["licence"]) for row in rows):
        lines.append(f"- {note}")
    (out / "MANIFEST.md").write_text("\n".join(lines) + "\n", encoding="utf-8")


def check(out: Path) -> int:
    """Compare a tree with its manifest; print what differs; 0 when nothing does."""
    manifest = out / "MANIFEST.json"
    if not manifest.is_file():
        print(f"{manifest}: no manifest; build the tree first", file=sys.stderr)
        return 2
    bad = 0
    for row in json.loads(manifest.read_text(encoding="utf-8")):
        folder = out / row["category"] / row["video"]
        counts = _counts(folder) if folder.is_dir() else {}
        if counts.get("input") != row["frames"] or counts.get("groundtruth") != row["masks"]:
            print(f"{folder}: {counts or 'missing'}, the manifest says {row['frames']} frames")
            bad += 1
    print(f"{out}: {'ok' if not bad else f'{bad} videos differ from the manifest'}")
    return 1 if bad else 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, required=True, help="the tree to write")
    parser.add_argument("--cdnet-git", type=Path, help=f"git directory of {CDNET_REPO}")
    parser.add_argument("--sbi-git", type=Path, help=f"git directory of {SBI_REPO}")
    parser.add_argument("--check", action="store_true", help="only verify an existing tree")
    args = parser.parse_args(argv)
    if args.check:
        return check(args.out)
    sources = {CDNET_REPO: args.cdnet_git, SBI_REPO: args.sbi_git}
    missing = [f"--{flag}" for flag, repo in (("cdnet-git", CDNET_REPO), ("sbi-git", SBI_REPO))
               if sources[repo] is None]  # fmt: skip
    if missing:
        parser.error(f"{' and '.join(missing)} needed (fetch the repositories first)")
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for video in VIDEOS:
        row = write_video(video, sources[video.repository], args.out)
        print(f"{video.category}/{video.name}: {row['frames']} frames, {row['masks']} masks")
        rows.append(row)
    write_manifest(args.out, rows)
    print(f"{args.out}: {len(rows)} videos; MANIFEST.json and MANIFEST.md written")
    return 0


if __name__ == "__main__":
    sys.exit(main())
