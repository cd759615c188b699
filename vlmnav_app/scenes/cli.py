"""`vlmnav-app scenes ...`: list, validate, generate, plan, gallery and export."""

from __future__ import annotations

import sys
from pathlib import Path

from ..errors import SceneError, UserError
from .variety_settings import LAYOUTS


def register(subparsers) -> None:
    parser = subparsers.add_parser(
        "scenes",
        help="list, validate and generate apartments",
        description="Scene files: the bundled apartments, validation of your own, procedural ones.",
    )
    commands = parser.add_subparsers(dest="scenes_command", metavar="SUBCOMMAND")
    parser.set_defaults(handler=lambda args: parser.print_help() or 0)

    listing = commands.add_parser("list", help="the bundled scenes with their rooms and object counts",
                                  description="List the bundled scenes: rooms, area, objects and categories.")
    listing.set_defaults(handler=_list)

    validate = commands.add_parser(
        "validate", help="check scene files",
        description="Check scene files (structure, names, overlaps, reachability). Prints one OK line per "
        "valid file; for an invalid one, one line naming the file, the field and the problem, and exits 2.",
    )
    validate.add_argument("files", nargs="+", metavar="FILE",
                          help="scene JSON file(s) or mesh homes (NAME.glb/.gltf/.obj/.ply, docs/SCENES.md)")
    validate.add_argument("--up", choices=("y", "z"), default=None,
                          help="a mesh home's up axis (default: detected from its horizontal surfaces)")
    validate.set_defaults(handler=_validate)

    generate = commands.add_parser(
        "generate", help="write a procedural apartment",
        description="Write a procedural apartment: the same seed always gives the same file.",
    )
    generate.add_argument("--seed", type=int, required=True, help="random seed (an integer)")
    generate.add_argument("--out", type=Path, required=True, help="where to write the scene JSON")
    generate.add_argument("--force", action="store_true", help="overwrite --out if it exists")
    generate.add_argument("--layout", choices=LAYOUTS, default="classic",
                          help="classic: rooms tiling a rectangle (default); varied: also hallways, "
                          "rooms with several doors, open plans and rooms of very different proportions")
    generate.set_defaults(handler=_generate)

    plan = commands.add_parser("plan", help="draw a top-down plan of a scene",
                               description="Draw a top-down plan (PNG) of a bundled scene or a scene file.")
    plan.add_argument("scene", help="bundled scene name or path to a JSON file")
    plan.add_argument("--out", type=Path, required=True, help="PNG file to write")
    plan.add_argument("--labels", choices=("id", "category", "none"), default="id", help="object labels")
    plan.set_defaults(handler=_plan)

    gallery = commands.add_parser(
        "gallery", help="render docs/gallery",
        description="Render one first-person image per object category (by the simulator's camera) "
        "and a top-down plan of every bundled scene.",
    )
    gallery.add_argument("--out", type=Path, default=Path("docs/gallery"), help="output folder (default docs/gallery)")
    gallery.add_argument("--plans-only", action="store_true", help="only the plans (no simulator needed)")
    gallery.add_argument("--categories", nargs="*", default=None, help="only these categories")
    gallery.set_defaults(handler=_gallery)

    export = commands.add_parser(
        "export", help="write an apartment in the HM3D-Semantics layout (GLB)",
        description="Write a bundled or generated apartment as DIR/NAME/NAME.glb (render mesh, vertex colours), "
        "NAME.semantic.glb (each object one flat colour) and NAME.semantic.txt (id, colour, category, "
        "region), Y-up metres as glTF and habitat expect (docs/SCENES.md, \"Export to HM3D layout\").",
    )
    export.add_argument("scene", metavar="NAME", help="bundled scene name or path to a scene JSON file")
    export.add_argument("--format", choices=("glb",), default="glb", help="the layout to write (default glb: HM3D-Semantics v0.2)")
    export.add_argument("--out", type=Path, default=Path("."), metavar="DIR", help="folder to write NAME/ into (default .)")
    export.add_argument("--force", action="store_true", help="overwrite an earlier export")
    export.set_defaults(handler=_export)


def _list(args) -> int:
    from .catalog import list_scenes, load_named

    print(f"{'scene':<16} {'area':>6} {'objects':>7} {'categories':>10}  rooms")
    for name in list_scenes():
        scene = load_named(name)
        area = sum((r.bounds[2] - r.bounds[0]) * (r.bounds[3] - r.bounds[1]) for r in scene.rooms)
        categories = len({o.category for o in scene.objects})
        rooms = ", ".join(room.name for room in scene.rooms)
        print(f"{name:<16} {area:>4.0f}m² {len(scene.objects):>7} {categories:>10}  {rooms}")
    return 0


def _validate(args) -> int:
    import time

    from . import validation  # noqa: F401  (import scipy before timing)
    from ..sim.mesh_check import check_mesh_home
    from .loader import load_scene
    from .mesh_home import is_mesh_reference, load_mesh_home

    failed = 0
    for file in args.files:
        start = time.perf_counter()
        try:
            if is_mesh_reference(file):
                scene = load_mesh_home(file, up=args.up)
                report = check_mesh_home(scene).lines()
            else:
                scene, report = load_scene(Path(file)), []
        except SceneError as error:
            print(f"error: {error}", file=sys.stderr)
            failed += 1
            continue
        seconds = time.perf_counter() - start
        categories = len({o.category for o in scene.objects})
        print(f"OK {file}: {len(scene.rooms)} rooms, {len(scene.objects)} objects in {categories} categories "
              f"({seconds:.2f} s)")
        for line in report:
            print(f"  {line}")
    return 2 if failed else 0


def _generate(args) -> int:
    from .generate import GeneratorSettings, generate_scene_json

    if args.out.exists() and not args.force:
        raise UserError(f"{args.out} exists; pass --force to overwrite it")
    if not args.out.parent.is_dir():
        raise UserError(f"folder {args.out.parent} does not exist")
    text = generate_scene_json(args.seed, GeneratorSettings(layout=args.layout))
    args.out.write_text(text, encoding="utf-8")
    print(f"wrote {args.out} (seed {args.seed}, {args.layout} layout)")
    return 0


def _plan(args) -> int:
    from .catalog import load_named
    from .plan import save_plan

    path = save_plan(load_named(args.scene), args.out, labels=args.labels)
    print(f"wrote {path}")
    return 0


def _gallery(args) -> int:
    from .catalog import bundled_dir, list_scenes
    from .categories import CATEGORIES
    from .gallery import write_gallery

    unknown = [c for c in args.categories or [] if c not in CATEGORIES]
    if unknown:
        raise UserError(f"unknown category {unknown[0]!r}; known: {', '.join(CATEGORIES)}")
    paths = [bundled_dir() / f"{name}.json" for name in list_scenes()]
    written = write_gallery(args.out, paths, categories=args.categories, plans_only=args.plans_only)
    total = sum(p.stat().st_size for p in written)
    print(f"wrote {len(written)} images to {args.out} ({total / 1e6:.2f} MB)")
    return 0



def _export(args) -> int:
    from .catalog import load_named
    from .export_hm3d import export_name, export_scene

    result = export_scene(load_named(args.scene), args.out, export_name(args.scene), force=args.force)
    names = ", ".join(path.name for path in result.paths)
    print(f"wrote {names} to {result.folder} ({len(result.objects)} objects, {result.triangles} triangles)")
    return 0
