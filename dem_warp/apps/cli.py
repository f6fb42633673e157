"""Command line: ``dem-warp run | scenes | specimen | convert | plot | info | sweep | identify``."""
from __future__ import annotations

import argparse
import errno
import math
import os
import signal
import sys
from pathlib import Path

from dem_warp.fileio import write_text


def version_text() -> str:
    """dem-warp's version and that of the Warp it runs on (read without importing Warp)."""
    from importlib.metadata import PackageNotFoundError, version
    import dem_warp
    try:
        warp = version("warp-lang")
    except PackageNotFoundError:
        warp = "not installed"
    return f"dem-warp {dem_warp.__version__} (warp-lang {warp}, Python {sys.version.split()[0]})"


FORMATS = ("dem-warp", "yade", "liggghts", "lammps-dump")


def number(lo: float | None = None, hi: float | None = None, open_lo: bool = True, kind=float):
    """An argparse type: a finite number (``kind``), above ``lo`` (excluded with ``open_lo``) and at
    most ``hi``; anything else is a usage error naming the option."""
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not {'an integer' if kind is int else 'a number'}") from None
        if kind is float and not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{text!r} is not a finite number")
        if lo is not None and (value < lo or (open_lo and value == lo)):
            raise argparse.ArgumentTypeError(f"{text} must be {'>' if open_lo else '>='} {lo:g}")
        if hi is not None and value > hi:
            raise argparse.ArgumentTypeError(f"{text} must be <= {hi:g}")
        return value
    parse.__name__ = kind.__name__
    return parse


POSITIVE, FRACTION = number(0.0), number(-1.0, 0.5)
COUNT, SEED = number(0, kind=int), number(0, open_lo=False, kind=int)


class Parser(argparse.ArgumentParser):
    """An argument parser that keeps what it was given: ``arguments`` (the actions of its
    options), ``commands`` (subcommand name -> (its parser, its help)), for the command's own
    documentation and tests."""

    def __init__(self, *args, **kw):
        self.arguments: list = []      # before argparse's own: it adds --help
        self.commands: dict = {}
        super().__init__(*args, **kw)

    def add_argument(self, *args, **kw):
        action = super().add_argument(*args, **kw)
        self.arguments.append(action)
        return action

    def add_command(self, sub, name: str, help: str):
        """A subcommand of ``sub`` (what add_subparsers returned), recorded in ``commands``."""
        parser = sub.add_parser(name, help=help)
        self.commands[name] = (parser, help)
        return parser


def build_parser() -> Parser:
    """The ``dem-warp`` command's parser: every subcommand and option, each with its help."""
    ap = Parser(prog="dem-warp", description="Mesoscale DEM of concrete on NVIDIA Warp.")
    ap.add_argument("--version", action="version", version=version_text(), help="print the version and exit")
    ap.add_argument("--debug", action="store_true", help="show the traceback of a failure instead of its message")
    sub = ap.add_subparsers(dest="command", required=True, parser_class=Parser)
    run = ap.add_command(sub, "run", help="run a scene (TOML); with no scene, the built-in demo: mortar (thesis "
                                     "Table 4) in simple compression on a thesis-like cube")
    run.add_argument("scene", nargs="*", help="scene file (.toml), or the name of a built-in scene "
                                              "('dem-warp scenes' lists them; default: demo); several: each in "
                                              "its own folder")
    run.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                     help="override a scene key (repeatable), e.g. --set protocol.strain_rate=2.0; "
                          "validated like the file")
    run.add_argument("--device", help="cpu, cuda, cuda:N or auto (default: the scene's, else auto)")
    run.add_argument("--out", type=Path, help="result directory (default ./dem-warp-<scene name>); with several "
                     "scenes, the folder that holds one directory per scene")
    run.add_argument("--batch", action="store_true", help="step the scenes together in one batch (one launch for "
                     "all: many small specimens on one GPU); each folder gets what the scene alone writes")
    run.add_argument("--overwrite", action="store_true", help="replace the run in an existing result directory")
    run.add_argument("--resume", action="store_true", help="continue the run of the result directory from its checkpoint")
    run.add_argument("--force-unlock", action="store_true", help="take over the folder's lock even where it cannot "
                     "be checked (a run of another host, a damaged lock): only when that run is known to be gone")
    run.add_argument("--quiet", action="store_true", help="no progress bar")
    spec = ap.add_command(sub, "specimen", help="build a specimen: gmsh mesh, Jerier packing; writes HDF5")
    spec.add_argument("--scene", type=Path, help="take the [specimen] section of this scene (other options ignored)")
    spec.add_argument("--shape", choices=["box", "cylinder"], default="box", help="specimen shape, axis z (box)")
    spec.add_argument("--size", type=float, default=0.025, help="box side or cylinder diameter, m (0.025)")
    spec.add_argument("--height", type=float, help="box or cylinder height, m (default: --size; cylinder 2x)")
    spec.add_argument("--rmin", type=float, default=0.369e-3, help="R_min, m (0.369e-3)")
    spec.add_argument("--rmax", type=float, default=1.108e-3, help="R_max, m (1.108e-3)")
    spec.add_argument("--k1", type=float, default=6.0, help="edge / radius ratio of the mesh (6)")
    spec.add_argument("--mesh", help="use this tetrahedral mesh (any meshio format) instead of --shape")
    spec.add_argument("--mesostructure", help="'synthetic' or a labelled volume (.tif, .npy, .h5)")
    spec.add_argument("--voxel-size", type=float, default=1e-4, help="voxel size of the volume, m (1e-4)")
    spec.add_argument("--mortar-label", type=int, default=0, help="label of mortar in the volume (0)")
    spec.add_argument("--pore-label", type=int, default=1, help="label of pores in the volume (1); others: aggregates")
    spec.add_argument("--dataset", default="labels", help="HDF5 dataset of the volume (labels)")
    spec.add_argument("--volume-out", help="write the synthetic volume here (.tif, .npy or .h5)")
    spec.add_argument("--vtk", help="also write the spheres as VTK points (.vtu/.vtp) for ParaView")
    spec.add_argument("--slice-png", help="also write a slice view (PNG) through the middle")
    spec.add_argument("--seed", type=SEED, default=0, help="seed of the packing and of the synthetic volume (0)")
    spec.add_argument("--out", type=Path, required=True, help="specimen file, .h5")
    spec.add_argument("--overwrite", action="store_true", help="replace an existing specimen file (never another "
                      "kind of file) and the side outputs (--vtk, --slice-png, --volume-out)")
    plot = ap.add_command(sub, "plot", help="PNG plots of a result file")
    plot.add_argument("result", type=Path, help="result file (result.h5 of 'dem-warp run')")
    plot.add_argument("--out", type=Path, help="folder of the plots (default: beside the result)")
    plot.add_argument("--format", nargs="+", default=["png"], choices=["png", "svg", "pdf"],
                      help="file formats of the plots (png; svg or pdf for papers)")
    plot.add_argument("--overwrite", action="store_true", help="replace plots that another program or a person "
                      "left there (a run's own are replaced anyway)")
    view = ap.add_command(sub, "view", help="pictures of a run's end state (sections by damage, phase and stress, "
                          "force chains, crack discs), drawn off-screen")
    view.add_argument("result_dir", type=Path, help="a run folder (the --out of 'dem-warp run')")
    view.add_argument("--out", type=Path, help="folder of the pictures (default: the run folder)")
    view.add_argument("--movie", action="store_true", help="also a GIF and an MP4 of the damage section over the "
                                                            "snapshots")
    view.add_argument("--matplotlib", action="store_true", help="draw the 3-D pictures with matplotlib even where VTK "
                                                                 "can render")
    view.add_argument("--overwrite", action="store_true", help="replace pictures that another program or a person "
                      "left there (those dem-warp drew are replaced anyway)")
    info = ap.add_command(sub, "info", help="summarise a specimen or result file")
    info.add_argument("file", type=Path, help="a dem-warp specimen or result file (.h5)")
    info.add_argument("--json", action="store_true", help="print the summary as JSON (SI units), for machines")
    scenes = ap.add_command(sub, "scenes", help="list the built-in scenes, or copy one out to edit")
    scenes.add_argument("--copy", nargs="+", metavar=("NAME", "DIR"), help="write scene NAME to DIR (default: here) "
                                                                       "as NAME.toml")
    conv = ap.add_command(sub, "convert", help="convert a specimen between dem-warp (.h5) and the sphere text formats of "
                                          "YADE (x y z r) and LIGGGHTS (read_data), or export a run's final state "
                                          "(its result.h5) to those and a LAMMPS dump (.dump) with damage and stress")
    conv.add_argument("input", type=Path, help="specimen to read (.h5, .txt / .dat / .yade, .data / .lmp), or a "
                                               "result.h5")
    conv.add_argument("output", type=Path, help="file to write; its format from --to or its suffix")
    conv.add_argument("--from", dest="source", choices=FORMATS, help="format of the input (default: from its suffix)")
    conv.add_argument("--to", dest="target", choices=FORMATS, help="format of the output (default: from its suffix)")
    conv.add_argument("--density", type=POSITIVE, default=2187.0, help="density written to LIGGGHTS atoms, kg/m3 "
                                                                    "(default: the thesis' mortar, 2187)")
    conv.add_argument("--overwrite", action="store_true", help="replace an existing output file")
    sw = ap.add_command(sub, "sweep", help="run the variants of a scene as tasks on dask.distributed")
    sw.add_argument("sweep", type=Path, help="sweep file, .toml ([sweep] scene, [sweep.grid], [[sweep.variants]])")
    sw.add_argument("--out", type=Path, help="sweep directory (default ./dem-warp-sweep-<name>)")
    sw.add_argument("--scheduler", help="address of an existing dask scheduler (default: a LocalCluster)")
    sw.add_argument("--workers", type=COUNT, help="LocalCluster workers (default: one per GPU, else per core)")
    sw.add_argument("--device", help="device of every task (default: each worker's GPU, else cpu)")
    sw.add_argument("--batch", action="store_true", help="step the tasks together in batches on one device (as "
                    "many as its memory holds, refilled as tasks end) instead of one task per worker")
    sw.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="override a key of the base scene (repeatable), validated like the file")
    idf = ap.add_command(sub, "identify", help="identify E, nu, T, C0 from macroscopic targets (MODEL.md §7)")
    idf.add_argument("--specimen", type=Path, required=True, help="specimen file the parameters are for (.h5)")
    idf.add_argument("--small", type=Path, help="a smaller specimen to identify on first (.h5)")
    idf.add_argument("--young", type=POSITIVE, help="macro Young's modulus, Pa (omitted: micro E kept, or found "
                     "from --tension-strain)")
    idf.add_argument("--poisson", type=FRACTION, help="macro Poisson ratio (omitted: micro nu kept)")
    idf.add_argument("--tension-strain", type=POSITIVE, help="axial strain at the tension peak (sets E when "
                     "--young is not given)")
    idf.add_argument("--compression-strain", type=POSITIVE, help="axial strain at the compression peak (then E "
                     "is found from it, and zeta from --tension-strain)")
    idf.add_argument("--tensile", type=POSITIVE, help="tensile strength, Pa")
    idf.add_argument("--compressive", type=POSITIVE, help="compressive strength, Pa")
    idf.add_argument("--triaxial", type=POSITIVE, nargs=2, metavar=("CONFINEMENT", "PEAK"),
                     help="a triaxial peak axial stress at a confinement, Pa")
    idf.add_argument("--strain-rate", type=POSITIVE, default=20.0, help="strain rate of the tests, 1/s (20)")
    idf.add_argument("--device", default="cpu", help="cpu or cuda (cpu)")
    idf.add_argument("--batch", action="store_true", help="the strength stage as rounds of trial runs stepped "
                     "together (a few rounds of one run's time each on a GPU)")
    idf.add_argument("--out", type=Path, help="also write the report as JSON")
    return ap


class QuietStdout:
    """Standard output that a reader who went away (a closed pipe: ``| head``) or a full device
    cannot stop: after the first failed write it writes nothing more, and says once why on
    stderr. A run's results are in its files, so the run goes on."""

    def __init__(self, stream):
        self.stream, self.failed = stream, None

    def write(self, text):
        if self.failed is None:
            try:
                return self.stream.write(text)
            except OSError as err:
                self.fail(err)
        return len(text)

    def flush(self):
        if self.failed is None:
            try:
                self.stream.flush()
            except OSError as err:
                self.fail(err)

    def fail(self, err: OSError) -> None:
        """From now on nothing is written; the stream's own flush at exit goes to /dev/null."""
        self.failed = err
        try:
            os.dup2(os.open(os.devnull, os.O_WRONLY), self.stream.fileno())
        except (OSError, ValueError, AttributeError):
            pass

    def __getattr__(self, name):
        return getattr(self.stream, name)


# what a command needs of the address space with Warp, HDF5 and VTK loaded (measured on this
# project's CPU machine, a small run and its VTK pictures: 2.0 GiB runs; 1.6 GiB crashes in VTK,
# 1.1-1.4 GiB fail to load a library, 0.9 GiB crashes at Warp's start)
ADDRESS_SPACE_NEEDED = 2 << 30


def check_address_space() -> None:
    """Refuses to start under an address-space limit (ulimit -v) too small for the libraries."""
    import resource
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft != resource.RLIM_INFINITY and soft < ADDRESS_SPACE_NEEDED:
        raise MemoryError(f"the address-space limit is {soft / 2**30:.2f} GiB (ulimit -v), below the "
                          f"{ADDRESS_SPACE_NEEDED / 2**30:.0f} GiB dem-warp needs to load Warp, HDF5 and VTK: raise "
                          "it (ulimit -v unlimited).")


def main(argv=None) -> int:
    """The command line. Every expected failure (a bad scene, option or file, a diverging run, a
    failed write) exits with status 1 and one message naming the file or key, the cause and the
    remedy; usage errors exit with 2 (argparse); SIGINT, SIGTERM and SIGHUP with 130, 143 and 129
    (a run after its checkpoint). ``--debug`` shows the traceback instead, for every command."""
    args = build_parser().parse_args(argv)
    command = {"identify": _identify, "sweep": _sweep, "specimen": _specimen, "plot": _plot, "info": _info,
               "view": _view, "scenes": _scenes, "convert": _convert}.get(args.command, _run)
    given = sys.stdout
    if not isinstance(given, QuietStdout):
        sys.stdout = QuietStdout(given)
    try:
        # a closed pipe and a file-size limit are errors to handle (EPIPE, EFBIG), not kills
        for name in ("SIGPIPE", "SIGXFSZ"):
            if hasattr(signal, name):
                signal.signal(getattr(signal, name), signal.SIG_IGN)
        check_address_space()
        status = command(args)
        sys.stdout.flush()
        failed = sys.stdout.failed
        if failed is not None and failed.errno != errno.EPIPE:      # a closed pipe: its reader wanted no more
            print(f"dem-warp {args.command}: writing to standard output failed ({failed.strerror}).",
                  file=sys.stderr)
            return 1
        return status
    except SystemExit:
        raise
    except KeyboardInterrupt:       # a second signal, or one before a command could note it
        print(f"dem-warp {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as err:       # noqa: BLE001 - one error path: the message, not the traceback
        from dem_warp.apps.errors import Interrupted, user_message
        if isinstance(err, Interrupted):
            print(f"dem-warp {args.command}: {err}", file=sys.stderr)
            return err.exit_status
        message = user_message(err, args.command)
        if args.debug or message is None:
            raise
        sys.exit(f"dem-warp {args.command}: {message}")
    finally:
        sys.stdout = given


def _run(args) -> int:
    from dem_warp.apps.errors import user_message
    from dem_warp.apps.job import run_scene, run_scenes_batched
    names = args.scene or [None]
    scenes = [scene_of_argument(name, args.overrides) for name in names]     # all checked before any runs
    if len(scenes) == 1 and not args.batch:
        scene, text, name = scenes[0]
        out = args.out or Path(f"dem-warp-{name}")
        summaries = [run_scene(scene, out, scene_text=text, device=args.device, overwrite=args.overwrite,
                               resume=args.resume, progress=not args.quiet, force_unlock=args.force_unlock)]
    else:
        folders = scene_folders([name for _, _, name in scenes], args.out)
        jobs = [(scene, out, text) for (scene, text, _), out in zip(scenes, folders)]
        if args.batch:
            summaries = run_scenes_batched(jobs, device=args.device, overwrite=args.overwrite,
                                           resume=args.resume)
        else:
            summaries = []
            for scene, out, text in jobs:       # one scene's failure is its own: the others run
                try:
                    summaries.append(run_scene(scene, out, scene_text=text, device=args.device,
                                               overwrite=args.overwrite, resume=args.resume,
                                               progress=not args.quiet, force_unlock=args.force_unlock))
                except Exception as err:       # noqa: BLE001 - reported with its scene, the rest go on
                    from dem_warp.apps.errors import Interrupted
                    message = user_message(err, "run")
                    if isinstance(err, Interrupted) or message is None or args.debug:
                        raise
                    summaries.append({"error": message, "out": str(out)})
                if "error" not in summaries[-1]:
                    print_summary(summaries[-1])
                    summaries[-1]["printed"] = True
    failed = 0
    for summary in summaries:
        if "error" in summary:
            failed += 1
            print(f"dem-warp run: {summary['out']}: FAILED: {summary['error']}", file=sys.stderr)
        elif not summary.get("printed"):
            print_summary(summary)
    return 1 if failed else 0


def scene_folders(names: list[str], parent: Path | None) -> list[Path]:
    """One result folder per scene: PARENT/<name> (or ./dem-warp-<name>), a repeated name numbered."""
    folders, seen = [], {}
    for name in names:
        seen[name] = seen.get(name, 0) + 1
        tag = name if seen[name] == 1 else f"{name}_{seen[name]}"
        folders.append(parent / tag if parent is not None else Path(f"dem-warp-{tag}"))
    return folders


def print_summary(summary: dict) -> None:
    print(f"{summary['n_spheres']} spheres, {summary['steps']} steps of dt = {summary['dt']:.3e} s on "
          f"{summary['device']} in {summary['wall_time_s']:.1f} s")
    for reason in summary["stops"]:
        print(f"  {reason}")
    if "peak_axial_stress" in summary:
        from dem_warp.output.results import no_peak_reached
        if no_peak_reached(summary):
            print(f"no peak reached before the strain limit: the largest axial stress was "
                  f"{summary['peak_axial_stress'] / 1e6:.2f} MPa (compression positive) at axial strain "
                  f"{summary['peak_axial_strain']:.3e}, deviator {summary['peak_deviator'] / 1e6:.2f} MPa")
        else:
            print(f"peak axial stress {summary['peak_axial_stress'] / 1e6:.2f} MPa (compression positive) at axial "
                  f"strain {summary['peak_axial_strain']:.3e}; peak deviator {summary['peak_deviator'] / 1e6:.2f} MPa")
    print("files:")
    for f in summary["files"]:
        print(f"  {f}")


def parse_overrides(items: list[str]) -> dict:
    """{'section.key': value} of ``--set`` items; a value is read as TOML (a number, true, a
    quoted string), else taken as a string."""
    import tomllib
    from dem_warp.scene.schema import SceneError
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or "." not in key.strip() or not all(part.strip() for part in key.split(".")):
            raise SceneError(f"--set {item!r}: write SECTION.KEY=VALUE, e.g. --set protocol.strain_rate=2.0.")
        if any(c in item for c in "\n\r\x00"):
            raise SceneError(f"--set {item!r}: a value is one line (it holds a line break).")
        try:
            parsed = tomllib.loads(f"v = {value.strip()}")
        except tomllib.TOMLDecodeError:
            parsed = {"v": value.strip()}      # a bare word: a string
        if set(parsed) != {"v"}:
            raise SceneError(f"--set {item!r}: the value must be one TOML value (a number, true, a quoted string).")
        out[key.strip()] = parsed["v"]
    return out


def scene_of_argument(scene, overrides: list[str]) -> tuple[dict, str, str]:
    """(validated scene, its text, its name) of ``dem-warp run``'s argument: a file, or a built-in
    scene by name (none: the demo), with the ``--set`` overrides applied and validated."""
    from dem_warp.scene.builtin import builtin_scenes, scene_text
    from dem_warp.scene.schema import SceneError, parse_scene_text, read_scene_file, scene_from_dict
    from dem_warp.apps.sweep import apply_overrides
    if scene is not None and not str(scene).strip():
        raise SceneError("dem-warp run '': an empty scene name; give a scene file, a built-in scene's name, or "
                         "nothing for the demo.")
    name = scene or "demo"
    path = Path(name)
    if path.suffix != ".toml" and not path.exists() and name in builtin_scenes():
        text, base_dir = scene_text(name), None
        data = parse_scene_text(text, f"built-in scene {name}")
    else:
        if not path.exists():
            raise SceneError(f"scene file {path} does not exist (built-in scenes: {', '.join(builtin_scenes())}).")
        data, text = read_scene_file(path)
        base_dir, name = path.parent, path.stem
    extra = parse_overrides(overrides)
    if extra:
        data = apply_overrides(data, extra)
        text += "\n# --set " + " --set ".join(overrides) + "\n"
    return scene_from_dict(data, base_dir), text, name


def _scenes(args) -> int:
    from dem_warp.scene.builtin import builtin_scenes, scene_text
    if not args.copy:
        for name, first_line in builtin_scenes().items():
            print(f"{name:<12} {first_line}")
        print("run one with 'dem-warp run NAME'; copy one out to edit with 'dem-warp scenes --copy NAME [DIR]'")
        return 0
    name, where = args.copy[0], Path(args.copy[1]) if len(args.copy) > 1 else Path(".")
    if name not in builtin_scenes():
        sys.exit(f"dem-warp scenes: no built-in scene {name!r} (there are: {', '.join(builtin_scenes())}).")
    if len(args.copy) > 2:
        sys.exit("dem-warp scenes: --copy takes NAME and at most one DIR.")
    where.mkdir(parents=True, exist_ok=True)
    target = where / f"{name}.toml"
    if target.exists():
        sys.exit(f"dem-warp scenes: {target} exists; it is left as it is.")
    write_text(target, scene_text(name))
    print(target)
    return 0


def _convert(args) -> int:
    from dem_warp.fileio import file_format
    from dem_warp.specimen.convert import convert
    if args.source in (None, "dem-warp") and file_format(args.input) == "dem-warp-result":
        from dem_warp.output.export import export_result
        written = export_result(args.input, args.output, args.target, density=args.density, overwrite=args.overwrite)
        print(f"{written} spheres of the run's final state written to {args.output}")
        return 0
    if args.target == "lammps-dump":
        sys.exit(f"dem-warp convert: a LAMMPS dump is written from a run's result.h5 (the final state), not from "
                 f"{args.input}.")
    written = convert(args.input, args.output, args.source, args.target, density=args.density,
                      overwrite=args.overwrite)
    print(f"{written} spheres written to {args.output}")
    return 0


def _identify(args) -> int:
    import json
    from dem_warp.apps.identify import Targets, UnreachableTarget, identify
    from dem_warp.specimen.files import Specimen
    for path in (args.specimen, args.small):
        if path is not None and not path.exists():
            sys.exit(f"dem-warp identify: specimen file {path} does not exist.")
    if args.young is not None and not args.young > 0:
        sys.exit(f"dem-warp identify: --young {args.young} Pa must be > 0.")
    if args.poisson is not None and not 0 <= args.poisson < 0.5:
        sys.exit(f"dem-warp identify: --poisson {args.poisson} must be in [0, 0.5).")
    if args.tension_strain is not None and not (args.tension_strain > 0 and args.tensile):
        sys.exit("dem-warp identify: --tension-strain must be > 0 and needs --tensile.")
    if args.compression_strain is not None and not (args.compression_strain > 0 and args.compressive):
        sys.exit("dem-warp identify: --compression-strain must be > 0 and needs --compressive.")
    targets = Targets(args.young, args.poisson, args.tensile, args.compressive,
                      tuple(args.triaxial) if args.triaxial else None, args.tension_strain, args.compression_strain)
    small = Specimen.load(args.small) if args.small else None

    def runs_of(runs):
        return [{"test": r.test, "specimen": r.specimen, "material": r.material,
                 "result": {k: float(v) for k, v in r.result.items()}, "seconds": r.seconds} for r in runs]
    try:
        report = identify(Specimen.load(args.specimen), targets, small=small, strain_rate=args.strain_rate,
                          device=args.device, batched=args.batch)
    except UnreachableTarget as err:      # the runs made so far are kept
        if args.out:
            write_text(args.out, json.dumps({"error": str(err), "runs": runs_of(err.runs)}, indent=1))
        sys.exit(f"dem-warp identify: {err}" + (f" (runs so far in {args.out})" if args.out else ""))
    print(report.format())
    if args.out:
        m = report.material
        write_text(args.out, json.dumps({
            "material": {k: getattr(m, k) for k in ("young", "poisson", "cohesion", "tensile_strength", "softening",
                                                   "internal_friction_angle", "contact_friction_angle", "density")},
            "residuals": report.residuals, "confirmed": report.confirmed, "runs": runs_of(report.runs)}, indent=1))
        print(f"report written to {args.out}")
    return 0


def _sweep(args) -> int:
    import importlib.util
    from dem_warp.apps.sweep import apply_overrides, load_sweep, run_batched, run_serial, run_sweep
    base, tasks, base_dir = load_sweep(args.sweep)
    if args.overrides:
        base = apply_overrides(base, parse_overrides(args.overrides))
    out = args.out or Path(f"dem-warp-sweep-{args.sweep.stem}")
    if args.batch:
        if args.scheduler or args.workers:
            sys.exit("dem-warp sweep: --batch runs the tasks on one device in this process; it takes no "
                     "--scheduler or --workers.")
        rows = run_batched(base, tasks, out, base_dir=base_dir, device=args.device)
    elif importlib.util.find_spec("distributed") is None:
        if args.scheduler or args.workers:
            sys.exit("dem-warp sweep: --scheduler and --workers need dask.distributed: "
                     "python3 -m pip install \"dem-warp[sweep]\".")
        print("dem-warp sweep: dask.distributed is not installed, so the tasks run one after the other here "
              "(python3 -m pip install \"dem-warp[sweep]\" for parallel workers).", file=sys.stderr)
        rows = run_serial(base, tasks, out, base_dir=base_dir, device=args.device)
    else:
        rows = run_sweep(base, tasks, out, base_dir=base_dir, scheduler=args.scheduler, workers=args.workers,
                         device=args.device)
    from dem_warp.output.results import peak_text
    for r in rows:
        peak = r.get("peak_axial_stress")
        shown = f"peak {peak_text(peak, r.get('peak_deviator'))}" if isinstance(peak, float) and peak == peak else ""
        print(f"{r['task']:40s} {r['status']:16s} {shown} {r.get('error', '')}")
    failed = sum(r["status"] == "failed" for r in rows)
    print(f"{len(rows)} tasks, {failed} failed; table in {out / 'sweep.csv'} and {out / 'sweep.h5'}")
    return 0


def _plot(args) -> int:
    from dem_warp.output.result_folder import writing_into
    from dem_warp.output.results import PLOTS, plot_result, read_result
    result = read_result(args.result)
    out = args.out or args.result.parent
    names = [f"{name}.{fmt}" for name in PLOTS for fmt in args.format]
    with writing_into(out, names, args.overwrite):
        paths = plot_result(result, out, tuple(args.format))
    for p in paths:
        print(p)
    return 0


def _view(args) -> int:
    from dem_warp.output.pictures import MOVIES, PICTURES, render
    from dem_warp.output.result_folder import writing_into
    if not (args.result_dir / "result.h5").exists():
        sys.exit(f"dem-warp view: {args.result_dir} holds no result.h5 (give the --out folder of 'dem-warp run').")
    out = args.out or args.result_dir
    with writing_into(out, list(PICTURES) + (list(MOVIES) if args.movie else []), args.overwrite):
        paths, how = render(args.result_dir, out, movie=args.movie,
                            backend="matplotlib" if args.matplotlib else "auto")
    print(f"drawn with {how}")
    for p in paths:
        print(p)
    return 0


def engineering(key: str, value) -> str:
    """A value as a person reads it: stresses in MPa, strains in %, moduli in GPa, times in s."""
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        return str(value)
    if "stress" in key or "deviator" in key or key.endswith("strength"):
        return f"{value / 1e6:.2f} MPa"
    if "strain" in key:
        return f"{100 * value:.4g} %"
    if "modulus" in key or key == "young":
        return f"{value / 1e9:.2f} GPa"
    if key.endswith("_s") or key == "dt":
        return f"{value:.4g} s"
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def _info(args) -> int:
    import json
    import h5py
    path = args.file
    if not path.exists():
        sys.exit(f"dem-warp info: {path} does not exist.")
    try:
        with h5py.File(path, "r") as f:
            kind = f.attrs.get("format")
    except OSError as err:
        raise ValueError(f"{path} is not an HDF5 file (a dem-warp specimen or result).") from err
    if kind == "dem-warp-result":
        from dem_warp.output.results import read_result
        from dem_warp.output.results import derived_quantities
        r = read_result(path)
        a, c = r["attrs"], r["curve"]
        derived = derived_quantities(r)
        if args.json:
            print(json.dumps({"file": str(path), "format": kind, "attrs": a, "summary": r["summary"],
                              "derived": derived, "points": len(c["step"])}, default=float, indent=1))
            return 0
        print(f"result of a {a['protocol']} test: {a['n_spheres']:,} spheres, {a['n_links']:,} links "
              f"({a['links_per_sphere']:.2f} per sphere), dt = {a['dt']:.3e} s, {a.get('steps', '?'):,} steps on "
              f"{a.get('device_name', a['device'])}, {a['wall_time_s']:.1f} s")
        i = int(abs(c["axial_stress"] - c["lateral_stress"]).argmax())
        print(f"{len(c['step'])} curve points; largest |deviator| "
              f"{abs(c['axial_stress'][i] - c['lateral_stress'][i]) / 1e6:.2f} MPa at axial strain "
              f"{100 * c['axial_strain'][i]:.4g} %; final broken-link fraction {c['broken_link_fraction'][-1]:.3f}")
        # a modulus the test does not give (E of a hydrostatic test, K of an axial one) is left out
        derived = {k: v for k, v in derived.items() if k not in r["summary"] and not (isinstance(v, float) and v != v)}
        for k, v in {**r["summary"], **derived}.items():
            shown = "; ".join(v) if isinstance(v, list) else engineering(k, v)
            print(f"  {k}: {shown or '-'}")
    elif kind == "dem-warp-specimen":
        from dem_warp.specimen.report import format_report, packing_report
        from dem_warp.specimen.files import PHASE_NAMES, Specimen
        spec = Specimen.load(path)
        counts = {name: int((spec.phase == k).sum()) for k, name in PHASE_NAMES.items()}
        if args.json:
            print(json.dumps({"file": str(path), "format": kind, "shape": spec.shape, "n_spheres": len(spec.radius),
                              "domain_min": spec.domain_min.tolist(), "domain_max": spec.domain_max.tolist(),
                              "radius_min": float(spec.radius.min()), "radius_max": float(spec.radius.max()),
                              "phases": counts}, indent=1))
            return 0
        lo, hi = spec.domain_min * 1e3, spec.domain_max * 1e3
        print(f"specimen ({spec.shape}), {len(spec.radius):,} spheres, domain "
              f"{' x '.join(f'{d:.2f}' for d in hi - lo)} mm, R {spec.radius.min() * 1e3:.3f} to "
              f"{spec.radius.max() * 1e3:.3f} mm")
        print(format_report(packing_report(spec.center, spec.radius, spec.domain(), None)))
        print(f"phases (spheres): {counts}")
    else:
        sys.exit(f"dem-warp info: {path} is neither a dem-warp specimen nor a result (format = {kind!r}).")
    return 0


def check_specimen_out(path: Path, overwrite: bool) -> None:
    """``specimen --out``: a new file, or with --overwrite an existing specimen file (never a
    result, a checkpoint or a file of another program); the folder must be writable."""
    from dem_warp.fileio import NAME_MAX
    from dem_warp.output.result_folder import check_writable
    if path.is_dir():
        sys.exit(f"dem-warp specimen: --out {path} is a directory; give a file name ending in .h5.")
    if len(path.name.encode()) > NAME_MAX:
        sys.exit(f"dem-warp specimen: --out {path.name[:40]}...: the name is {len(path.name.encode())} bytes, more "
                 f"than the {NAME_MAX} a file name may have.")
    check_writable(path.parent if str(path.parent) else Path("."))
    if not path.exists():
        return
    if not overwrite:
        sys.exit(f"dem-warp specimen: {path} exists; pass --overwrite to replace it.")
    import h5py
    try:
        with h5py.File(path, "r") as f:
            kind = f.attrs.get("format")
    except OSError:
        kind = None
    if kind != "dem-warp-specimen":
        sys.exit(f"dem-warp specimen: {path} is not a dem-warp specimen file (format {kind!r}); --overwrite "
                 "replaces only specimen files.")


def _specimen(args) -> int:
    from dem_warp.specimen.build import build_specimen
    from dem_warp.specimen.report import format_report
    from dem_warp.apps.errors import StopSignals
    from dem_warp.fileio import refuse_existing
    if args.scene is not None:
        from dem_warp.scene.schema import load_scene
        sp = load_scene(args.scene)[0]["specimen"]
        args.shape, args.size, args.height = sp["shape"], sp["size"], sp["height"] or None
        args.rmin, args.rmax, args.k1, args.seed = sp["r_min"], sp["r_max"], sp["k1"], sp["seed"]
        args.mesostructure, args.voxel_size = sp["mesostructure"] or None, sp["voxel_size"]
    check_specimen_out(args.out, args.overwrite)
    for option, side in (("--vtk", args.vtk), ("--slice-png", args.slice_png), ("--volume-out", args.volume_out)):
        if side:       # before the build: a file that is there stays unless --overwrite
            refuse_existing(side, args.overwrite, option)
    with StopSignals() as signals:      # a signal stops the build between its stages, nothing written
        spec, report = build_specimen(args.shape, args.size, args.height, args.rmin, args.rmax, args.k1,
                                      mesh_file=args.mesh, mesostructure=args.mesostructure, seed=args.seed,
                                      voxel_size=args.voxel_size, mortar_label=args.mortar_label,
                                      pore_label=args.pore_label, dataset=args.dataset, volume_out=args.volume_out,
                                      stop=signals.stop_here)
        signals.stop_here()
        signals.deferring = True       # the files are written whole, the side outputs too
        spec.save(args.out)
        print(format_report(report))
        print(f"specimen written to {args.out}")
        if args.vtk:
            from dem_warp.output.specimen_views import write_vtk
            write_vtk(spec, args.vtk)
            print(f"VTK points written to {args.vtk}")
        if args.slice_png:
            from dem_warp.output.specimen_views import slice_png
            slice_png(spec, args.slice_png)
            print(f"slice view written to {args.slice_png}")
        signals.stop_here("the specimen had been built; its files are written.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
