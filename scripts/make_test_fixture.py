"""Write the hermetic test fixture: a real slice of one INTERACTION recording and its map, cropped (tests/fixtures).

The default test tier reads only this (no ../shared): the first FRAMES frames of SMALL_RECORDING, and of its map
only the lanelets (with their ways and nodes) that some scene of the slice can select, i.e. with a lane piece
point within the scene lane radius of an agent's position; OSM bookkeeping attributes are dropped and the map is
gzipped (`unpack_fixture` in tests/helpers.py writes the data-root layout the readers expect). The script then
checks that every scene of the slice is identical, array for array, whether built from the fixture or from the
full data.

Usage: .venv/bin/python scripts/make_test_fixture.py [--data-root ../shared/data/interaction]
"""

from __future__ import annotations

import argparse
import gzip
import sys
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from helpers import FIXTURE_ROOT, SMALL_RECORDING, unpack_fixture  # noqa: E402

from model import io_spec  # noqa: E402
from model.data import interaction as ia  # noqa: E402

FRAMES = 300  # 30 s: 27 windows of the first 12 tracks


def slice_tracks(src: Path, dst: Path, frames: int) -> np.ndarray:
    """Copy the rows with frame_id <= frames (gzip, no timestamp); returns their (x, y) positions."""
    df = ia.read_tracks(src)
    part = df[df.frame_id <= frames]
    dst.parent.mkdir(parents=True, exist_ok=True)
    with gzip.GzipFile(dst, "wb", mtime=0) as f:
        f.write(part.to_csv(index=False).encode())
    return part[["x", "y"]].to_numpy()


def lanelets_near(map_file: Path, xy: np.ndarray, radius: float) -> set[int]:
    """Ids of the lanelets with a lane piece point within `radius` of any of the positions `xy` (map frame)."""
    lanes = ia.load_lane_set(map_file)
    pts = lanes.points.reshape(-1, 2).astype(np.float64)
    near = np.zeros(len(pts), bool)
    for chunk in np.array_split(xy, max(1, len(xy) // 256)):
        d2 = ((pts[:, None] - chunk[None]) ** 2).sum(-1)
        near |= (d2 <= radius**2).any(1)
    piece_near = near.reshape(lanes.num_lanes, -1).any(1)
    return {int(i) for i in lanes.source_id[piece_near]}


def crop_osm(src: Path, dst: Path, keep: set[int]) -> None:
    """Keep the lanelet relations in `keep`, their member ways and those ways' nodes; drop the rest."""
    tree = ET.parse(src)
    root = tree.getroot()
    rels = [r for r in root.findall("relation") if int(r.get("id")) in keep]
    ways = {int(m.get("ref")) for r in rels for m in r.iter("member") if m.get("type") == "way"}
    for r in rels:  # regulatory elements are not kept: drop the references to them
        for m in [m for m in r.findall("member") if m.get("type") != "way"]:
            r.remove(m)
    way_els = [w for w in root.findall("way") if int(w.get("id")) in ways]
    nodes = {int(n.get("ref")) for w in way_els for n in w.iter("nd")}
    for el in list(root):
        kind, ident = el.tag, el.get("id")
        for attr in ("visible", "version", "action", "timestamp", "uid", "user", "changeset"):
            el.attrib.pop(attr, None)
        drop = (
            (kind == "node" and int(ident) not in nodes)
            or (kind == "way" and int(ident) not in ways)
            or (kind == "relation" and int(ident) not in keep)
        )
        if drop:
            root.remove(el)
    ET.indent(tree, space="")
    dst.parent.mkdir(parents=True, exist_ok=True)
    with gzip.GzipFile(dst, "wb", mtime=0) as f:
        tree.write(f, encoding="UTF-8", xml_declaration=True)


def check_same_scenes(full_root: Path, fixture_root: Path, recording: str, frames: int) -> int:
    """Every window of the slice built from both roots: identical arrays (lanes compared by content)."""
    loc = recording.split("/")[0]
    out = []
    for root in (full_root, fixture_root):
        df = ia.read_tracks(ia.track_path(root, recording))
        lanes = ia.load_lane_set(ia.map_path(root, loc))
        w = ia.build_windows(df[df.frame_id <= frames], lanes)
        w["lane_points"] = lanes.points[w.pop("lane_idx")]
        out.append(w)
    full, fix = out
    for key in full:
        np.testing.assert_array_equal(full[key], fix[key], err_msg=key)
    return len(full["window"])


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data-root", type=Path, default=ia.default_data_root())
    args = p.parse_args()
    loc = SMALL_RECORDING.split("/")[0]
    xy = slice_tracks(
        ia.track_path(args.data_root, SMALL_RECORDING),
        FIXTURE_ROOT / "recorded_trackfiles" / f"{SMALL_RECORDING}.csv.gz",
        FRAMES,
    )
    keep = lanelets_near(ia.map_path(args.data_root, loc), xy, io_spec.SCENE_LANE_RADIUS)
    crop_osm(ia.map_path(args.data_root, loc), FIXTURE_ROOT / "maps" / f"{loc}.osm.gz", keep)
    with tempfile.TemporaryDirectory() as tmp:
        n = check_same_scenes(args.data_root, unpack_fixture(FIXTURE_ROOT, Path(tmp)), SMALL_RECORDING, FRAMES)
    sizes = {str(f.relative_to(ROOT)): f.stat().st_size for f in sorted(FIXTURE_ROOT.rglob("*")) if f.is_file()}
    print(f"{n} scenes identical to the full data; {len(keep)} lanelets kept; bytes: {sizes}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
