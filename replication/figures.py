"""``python -m replication.figures [--data DIR] [--results DIR]``: every figure, table and the report.

Each ``notebooks/*.py`` (jupytext percent format, the only form kept in git) is converted to a
notebook in a temporary folder under ``build/figures/`` (removed afterwards), executed headless (nbconvert's ExecutePreprocessor, kernel
``python3``, MPLBACKEND=Agg) with ``REPLICATION_DATA`` / ``REPLICATION_RESULTS`` pointing at the
chosen folders, and kept executed under ``RESULTS/notebooks/``. The notebooks write their figures
to ``RESULTS/figures/`` (PNG and SVG), and each executed notebook shows its figures inline as
those PNG files, byte for byte (``replication.plotting.savefig``), so it renders in a browser or on
GitHub and changes exactly when a figure file does. Then ``replication.report`` writes
``RESULTS/REPORT.md`` and ``RESULTS/tables/``.

The idea of one executed source per figure group, rebuilt by make, follows cebra-figures
(AdaptiveMotorControlLab/cebra-figures). A failing cell stops the build with a non-zero exit status
that names the notebook and the cell's error; the partly executed notebook is kept as
``RESULTS/notebooks/<name>.failed.ipynb``.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import tempfile
import time
from pathlib import Path

from replication.experiments import plan
from replication.html_pages import render
from replication.report.build import generate
from replication.runfiles import LOG

REPO = Path(__file__).resolve().parents[1]
NOTEBOOKS = REPO / "notebooks"
BUILD = REPO / "build" / "figures"
RUNS = tuple(r.id for r in plan("paper"))
"""The runs the notebooks read (sweep-nd3 is the main run)."""
ANSI = re.compile(r"\x1b\[[0-9;]*m")
TIMEOUT = 600
"""Seconds a single cell may run."""


class FigureError(RuntimeError):
    """A notebook failed to execute."""


def notebook_sources(folder: Path = NOTEBOOKS, only: list[str] | None = None) -> list[Path]:
    paths = sorted(p for p in folder.glob("*.py") if not p.name.startswith("_"))
    if only:
        unknown = set(only) - {p.stem for p in paths}
        if unknown:
            raise FigureError(f"unknown notebook(s): {', '.join(sorted(unknown))}; known: {', '.join(p.stem for p in paths)}")
        paths = [p for p in paths if p.stem in only]
    return paths


def execute(source: Path, data_dir: Path, results_dir: Path, build_dir: Path) -> tuple[Path, float]:
    """Convert, execute and keep one notebook; return (executed notebook, seconds)."""
    import jupytext
    import nbformat
    from nbconvert.preprocessors import CellExecutionError, ExecutePreprocessor
    from traitlets.config import Config

    build_dir.mkdir(parents=True, exist_ok=True)
    nb = jupytext.read(source)
    for i, cell in enumerate(nb.cells):  # stable ids, so a rebuild changes no byte of an unchanged notebook
        cell["id"] = f"{source.stem}-{i}"
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    built = build_dir / f"{source.stem}.ipynb"
    nbformat.write(nb, built)

    env_keys = {"REPLICATION_DATA": _shown(data_dir), "REPLICATION_RESULTS": _shown(results_dir),
                "MPLBACKEND": "Agg", "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS", "1"),
                "PYTHONHASHSEED": "0"}
    saved = {k: os.environ.get(k) for k in env_keys}
    os.environ.update(env_keys)  # the kernel inherits this process's environment
    t0 = time.perf_counter()
    out_dir = results_dir / "notebooks"
    out_dir.mkdir(parents=True, exist_ok=True)
    executed = out_dir / f"{source.stem}.ipynb"
    failed = out_dir / f"{source.stem}.failed.ipynb"
    failed.unlink(missing_ok=True)
    try:
        # IPC sockets in the build folder: the kernel's channels never open a TCP port (so ipykernel
        # has no unencrypted TCP to warn about)
        ipc = Config({"KernelManager": {"transport": "ipc", "ip": str(build_dir / f"{source.stem}-kernel")}})
        ep = ExecutePreprocessor(timeout=TIMEOUT, kernel_name="python3", config=ipc)
        try:
            ep.preprocess(nb, {"metadata": {"path": str(REPO)}})
        except CellExecutionError as err:
            nbformat.write(nb, failed)  # the partly executed notebook, for inspection
            shown = source.resolve().relative_to(REPO) if source.resolve().is_relative_to(REPO) else source
            raise FigureError(f"notebook {shown} failed (partly executed copy: {failed}):\n{_cell_error(err)}") from None
        except Exception as err:  # timeout, dead kernel, missing kernel
            nbformat.write(nb, failed)
            raise FigureError(f"notebook {source.name} did not run: {type(err).__name__}: {err}") from None
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    _strip_volatile(nb)
    nbformat.write(nb, executed)
    return executed, time.perf_counter() - t0


def _shown(path: Path) -> str:
    """A folder as the notebooks (run in the repository root) get it: relative to the root when
    inside it, so that executed notebooks do not depend on where the repository lies."""
    path = path.resolve()
    return str(path.relative_to(REPO)) if path.is_relative_to(REPO) else str(path)


def _cell_error(err) -> str:
    """The failing cell's error: its type, message and the last lines of the traceback."""
    name, value = getattr(err, "ename", "") or "", getattr(err, "evalue", "") or ""
    text = ANSI.sub("", str(err)).strip().splitlines()
    tail = "\n".join(text[-25:])
    return f"{name}: {value}\n{tail}" if name else tail


def _strip_volatile(nb) -> None:
    """Drop execution timestamps so a rebuild on the same data gives the same file. Outputs are
    kept as they are: text, and images that hold a figure file's bytes with empty metadata
    (``replication.plotting.show_png``), both fixed by the data."""
    for cell in nb.cells:
        cell.get("metadata", {}).pop("execution", None)


def data_problems(data_dir: Path) -> list[str]:
    """What in ``data_dir``'s run folders disagrees with their manifests (every file by sha256)."""
    from replication.rundir import manifest_problems
    from replication.store import run_folders

    if not Path(data_dir).is_dir():
        return []
    return [p for run in run_folders(Path(data_dir))[0] for p in manifest_problems(run)]


def build(data_dir: str | Path = "data", results_dir: str | Path = "results", only: list[str] | None = None,
          report: bool = True, log=print, notebooks: Path = NOTEBOOKS) -> list[Path]:
    """Execute the notebooks in order, then write the report and the HTML pages (results/html/, from every
    notebook in results/notebooks/). Raises ``FigureError`` on failure."""
    data_dir, results_dir = Path(data_dir), Path(results_dir)
    missing = [e for e in RUNS if not (data_dir / e / LOG).exists()]
    if missing and not only and Path(notebooks) == NOTEBOOKS:  # a partial build may need fewer runs
        raise FigureError(f"{data_dir}/ lacks the run(s) {', '.join(missing)}; run `python -m replication replicate` "
                          "first, or build from the reduced-length runs: "
                          "`python -m replication.figures --data scratch/quick/data --results scratch/quick/results`")
    bad = data_problems(data_dir)
    if bad:
        raise FigureError(f"{len(bad)} problem(s) in {data_dir}/, so nothing is drawn from it; the first: {bad[0]} "
                          f"(`python -m replication verify {data_dir}` lists them; restore the files, e.g. from git)")
    results_dir.mkdir(parents=True, exist_ok=True)
    done = []
    sources = notebook_sources(Path(notebooks), only)
    if not sources:
        raise FigureError(f"no notebook sources (*.py) in {notebooks}")
    BUILD.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="figures-", dir=BUILD) as build_dir:
        for source in sources:
            path, seconds = execute(source, data_dir, results_dir, Path(build_dir))
            log(f"{source.name:<22} {seconds:6.1f} s -> {path}")
            done.append(path)
    if report:

        t0 = time.perf_counter()
        path = generate(data_dir, results_dir)
        log(f"{'report':<22} {time.perf_counter() - t0:6.1f} s -> {path}")
        done.append(path)

    t0 = time.perf_counter()  # every page, also after --only: a notebook rebuilt alone must not leave its page stale
    pages = render(results_dir)
    log(f"{'html':<22} {time.perf_counter() - t0:6.1f} s -> {results_dir / 'html'} ({len(pages)} pages)")
    return done


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m replication.figures", description="Execute the figure notebooks and write the report.")
    p.add_argument("--data", default="data", help="folder of finished runs (default data/)")
    p.add_argument("--results", default="results", help="output folder (default results/)")
    p.add_argument("--only", nargs="*", default=None, help="run only these notebooks (by name, e.g. main_run)")
    p.add_argument("--no-report", action="store_true", help="skip REPORT.md")
    p.add_argument("--notebooks", default=str(NOTEBOOKS), help="folder of the jupytext sources (default notebooks/)")
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    try:
        build(args.data, args.results, args.only, not args.no_report, notebooks=Path(args.notebooks))
    except FigureError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    except OSError as err:  # e.g. a read-only results folder
        print(f"error: cannot write the figures: {err.strerror or err}: {err.filename or args.results}", file=sys.stderr)
        return 1
    print(f"done in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
