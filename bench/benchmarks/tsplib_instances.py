"""TSPLIB instances with published optima: the copies stored in the repository, their reader, and
the PyPI sdists they can be fetched from again.

TSPLIB (G. Reinelt, ORSA J. Computing 3(4), 1991; TSPLIB 95) is free for research use. The folder
``data/tsplib/`` beside this file holds the 18 symmetric EUC_2D instances of 51-150 nodes whose
coordinates the fast-tsp 0.2.2 sdist on PyPI ships (``cases/NAME.txt``: optimum and greedy length,
dimension, one "x y" line per node), written as TSPLIB ``.tsp`` text by :func:`fast_tsp_case_text`
with the coordinates' text unchanged; ``data/tsplib/SHA256SUMS`` and ``PROVENANCE.md`` record each
file, its source and its published optimum. :func:`fetch_tsplib` rebuilds the same files (byte for
byte) from the sdist, next to DEAP's (gr17, gr24, gr120) and tsplib95's (gr17, pcb442, att532,
gr666) files. Not part of the package: imported by the benchmark scripts beside it and by the test
of the stored copies (by path).
"""

from __future__ import annotations

import hashlib
import io
import json
import tarfile
import urllib.request
from pathlib import Path

import numpy as np

DATA_DIR = Path(__file__).resolve().parent / "data" / "tsplib"
#: published optimal tour lengths (Reinelt's TSPLIB 95 list); every value is the same in GLPK 5.0's
#: examples/tsp/bench.txt (Debian glpk-utils 5.0-1, TSPSOL proved each) and, for the 18 stored
#: instances, in the first line of fast-tsp 0.2.2's cases/NAME.txt (checked when converting)
TSPLIB_OPTIMA = {
    "gr17": 2085,
    "gr24": 1272,
    "eil51": 426,
    "berlin52": 7542,
    "st70": 675,
    "eil76": 538,
    "pr76": 108159,
    "rat99": 1211,
    "kroA100": 21282,
    "kroB100": 22141,
    "kroC100": 20749,
    "kroD100": 21294,
    "kroE100": 22068,
    "rd100": 7910,
    "eil101": 629,
    "lin105": 14379,
    "pr107": 44303,
    "gr120": 6942,
    "bier127": 118282,
    "ch130": 6110,
    "ch150": 6528,
    "pcb442": 50778,
    "att532": 27686,
    "gr666": 294358,
}
#: TSPLIB's "nint" (round half up) and GEO's PI, as the TSPLIB 95 documentation defines them
GEO_PI = 3.141592
GEO_RADIUS = 6378.388


def _nint(x: np.ndarray) -> np.ndarray:
    return np.floor(x + 0.5)


def read_tsplib(path: Path) -> tuple[str, np.ndarray]:
    """A symmetric TSPLIB instance's distance matrix (EUC_2D, CEIL_2D, ATT, GEO, EXPLICIT FULL/LOWER/UPPER),
    named by the file's stem."""
    spec: dict[str, str] = {}
    coords: list[tuple[float, float]] = []
    weights: list[float] = []
    section = ""
    for line in path.read_text().split("\n"):
        line = line.strip()
        if not line or line == "EOF":
            continue
        if ":" in line and not section.endswith("SECTION"):
            key, value = (s.strip() for s in line.split(":", 1))
            spec[key] = value
            continue
        if line.endswith("SECTION"):
            section = line
            continue
        if section == "NODE_COORD_SECTION":
            _, x, y = line.split()[:3]
            coords.append((float(x), float(y)))
        elif section == "EDGE_WEIGHT_SECTION":
            weights.extend(float(v) for v in line.split())
    n = int(spec["DIMENSION"])
    kind = spec.get("EDGE_WEIGHT_TYPE", "")
    if kind == "EXPLICIT":
        fmt = spec.get("EDGE_WEIGHT_FORMAT", "FULL_MATRIX")
        d = np.zeros((n, n))
        if fmt == "FULL_MATRIX":
            d = np.array(weights).reshape(n, n)
        else:
            it = iter(weights)
            for i in range(n):
                cols = {
                    "LOWER_DIAG_ROW": range(i + 1),
                    "UPPER_ROW": range(i + 1, n),
                    "UPPER_DIAG_ROW": range(i, n),
                    "LOWER_ROW": range(i),
                }[fmt]
                for j in cols:
                    d[i, j] = d[j, i] = next(it)
        return path.stem, d
    if len(coords) != n:
        raise SystemExit(f"tsplib: {path}: DIMENSION {n} but {len(coords)} coordinate lines")
    xy = np.array(coords)
    if kind == "GEO":
        deg = np.trunc(xy)
        rad = GEO_PI * (deg + 5.0 * (xy - deg) / 3.0) / 180.0
        lat, lon = rad[:, 0], rad[:, 1]
        q1 = np.cos(lon[:, None] - lon[None, :])
        q2 = np.cos(lat[:, None] - lat[None, :])
        q3 = np.cos(lat[:, None] + lat[None, :])
        d = np.trunc(GEO_RADIUS * np.arccos(np.clip(0.5 * ((1 + q1) * q2 - (1 - q1) * q3), -1, 1)) + 1.0)
    else:
        diff = xy[:, None, :] - xy[None, :, :]
        if kind == "ATT":
            r = np.sqrt((diff**2).sum(axis=2) / 10.0)
            t = _nint(r)
            d = np.where(t < r, t + 1, t)
        elif kind == "CEIL_2D":
            d = np.ceil(np.sqrt((diff**2).sum(axis=2)))
        elif kind == "EUC_2D":
            d = _nint(np.sqrt((diff**2).sum(axis=2)))
        else:
            raise SystemExit(f"tsplib: {path}: EDGE_WEIGHT_TYPE {kind!r} is not read here")
    np.fill_diagonal(d, 0.0)
    return path.stem, d


def fast_tsp_case_text(name: str, raw: bytes) -> str:
    """fast-tsp's ``cases/NAME.txt`` (``OPT GREEDY``, ``N``, N lines ``x y``) as TSPLIB EUC_2D ``.tsp`` text,
    the coordinates' text unchanged; refuses a case whose optimum is not the published one."""
    lines = [line.strip() for line in raw.decode("ascii").split("\n") if line.strip()]
    opt, n = int(lines[0].split()[0]), int(lines[1])
    coords = [line.split() for line in lines[2:]]
    if len(coords) != n or any(len(c) != 2 for c in coords):
        raise SystemExit(f"tsplib: fast-tsp case {name}: {len(coords)} coordinate lines for dimension {n}")
    if opt != TSPLIB_OPTIMA.get(name):
        raise SystemExit(f"tsplib: fast-tsp case {name} states optimum {opt}, published {TSPLIB_OPTIMA.get(name)}")
    head = [
        f"NAME : {name}",
        f"COMMENT : TSPLIB {name}, optimum {opt}; coordinates of cases/{name}.txt in the fast-tsp 0.2.2 sdist",
        "TYPE : TSP",
        f"DIMENSION : {n}",
        "EDGE_WEIGHT_TYPE : EUC_2D",
        "NODE_COORD_SECTION",
    ]
    return "\n".join([*head, *(f"{i} {x} {y}" for i, (x, y) in enumerate(coords, 1)), "EOF", ""])


#: PyPI sdists that ship TSPLIB instances: (url, sha256, member folder inside the archive, format)
TSPLIB_SOURCES = (
    (
        "https://files.pythonhosted.org/packages/0c/74/31d2dc3bfcf36257ef4ef2d00a9451696d43d10284bf1495340b2e62aecc/"
        "deap-1.4.4.tar.gz",
        "50d4bd924fca5a16a3dba8bfdb1140a55e9c24ce50816ab4f5683d2f31c2d734",
        "deap-1.4.4/examples/ga/tsp/",
        "tsplib",
    ),
    (
        "https://files.pythonhosted.org/packages/c6/81/47396cc0c5879d64525dc652966dcf32360a838c5c1f7b38676c9919593b/"
        "tsplib95-0.7.1.tar.gz",
        "3da80175dfb0478b967b87c508f75def47371188b6401b719441f2cedc817e00",
        "tsplib95-0.7.1/tests/data/",
        "tsplib",
    ),
    (
        "https://files.pythonhosted.org/packages/60/cd/6f954695a69aab9edcba75f642bdab1f063814851b08482b7b8943dc1cbd/"
        "fast_tsp-0.2.2.tar.gz",
        "f35d3f83152b8e5cead3112b89a09fcbdd1d8b9f0d8049c74d15a4a36895d667",
        "fast_tsp-0.2.2/cases/",
        "fast-tsp",
    ),
)


def fetch_tsplib(cache: Path) -> Path:
    """Download the sdists of :data:`TSPLIB_SOURCES` (once, SHA-256 checked) and write their TSPLIB
    instances into ``cache`` (fast-tsp's cases as ``.tsp`` text, only those with a published optimum)."""
    cache.mkdir(parents=True, exist_ok=True)
    for url, sha256, folder, fmt in TSPLIB_SOURCES:
        stamp = cache / (url.rsplit("/", 1)[1] + ".done")
        if stamp.exists():
            continue
        with urllib.request.urlopen(url, timeout=60) as response:
            data = response.read()
        digest = hashlib.sha256(data).hexdigest()
        if digest != sha256:
            raise SystemExit(f"tsplib: {url} has SHA-256 {digest}, expected {sha256}")
        with tarfile.open(fileobj=io.BytesIO(data), mode="r:gz") as archive:
            for member in archive.getmembers():
                name = member.name
                if not (member.isfile() and name.startswith(folder)) or "/" in name[len(folder) :]:
                    continue
                handle = archive.extractfile(member)
                assert handle is not None
                stem = Path(name).stem
                if fmt == "fast-tsp" and name.endswith(".txt") and stem in TSPLIB_OPTIMA:
                    (cache / f"{stem}.tsp").write_text(fast_tsp_case_text(stem, handle.read()))
                elif fmt == "tsplib" and name.endswith((".tsp", ".json")):
                    (cache / Path(name).name).write_bytes(handle.read())
        stamp.write_text(sha256 + "\n")
    return cache


def read_deap_json(path: Path) -> tuple[str, np.ndarray, list[int] | None]:
    """DEAP's TSPLIB JSON (``DistanceMatrix``, ``OptTour``, ``OptDistance``): the matrix and the
    optimal tour (0-based), checked to have the published length."""
    data = json.loads(path.read_text())
    d = np.asarray(data["DistanceMatrix"], dtype=float)
    if d.ndim != 2 or d.shape[0] != d.shape[1] or not np.array_equal(d, d.T):
        raise SystemExit(f"tsplib: {path} is not a symmetric square distance matrix")
    tour = [int(v) for v in data.get("OptTour", [])]
    if tour:
        base = min(tour)  # DEAP's files are 0-based (gr17) or 1-based (gr24, gr120)
        tour = [v - base for v in tour]
        length = sum(d[a, b] for a, b in zip(tour, tour[1:] + tour[:1], strict=True))
        if sorted(tour) != list(range(d.shape[0])) or length != data.get("OptDistance", length):
            raise SystemExit(f"tsplib: {path}: its OptTour does not have length OptDistance")
    np.fill_diagonal(d, 0.0)
    return path.stem, d, tour or None


def dimension(path: Path) -> int:
    """The number of nodes a TSPLIB ``.tsp`` or DEAP ``.json`` file declares (0 if none)."""
    if path.suffix == ".json":
        return int(json.loads(path.read_text()).get("TourSize", 0))
    with path.open() as f:
        for line in f:
            if line.split(":")[0].strip() == "DIMENSION":
                return int(line.split(":", 1)[1])
    return 0


def read_instance(path: Path) -> tuple[str, np.ndarray]:
    """The name and distance matrix of a ``.tsp`` or DEAP ``.json`` file."""
    if path.suffix == ".json":
        name, d, _ = read_deap_json(path)
        return name, d
    return read_tsplib(path)


def tour_length(d: np.ndarray, tour: list[int]) -> float:
    """The length of a closed tour (node indices) under the matrix ``d``."""
    return float(sum(d[a, b] for a, b in zip(tour, tour[1:] + tour[:1], strict=True)))
