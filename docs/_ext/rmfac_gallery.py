"""The sphinx-gallery set-up of the rmfac docs: ``examples/*.py`` rendered and executed.

- The scripts are copied, with ``examples/scenarios``, into a staging folder under
  ``docs/_build`` together with the gallery header ``docs/gallery_header.txt`` (sphinx-gallery
  wants a header file inside the examples folder, and ``examples/`` holds only the scripts).
  The staging folder is also the working folder of the runs, so whatever the scripts write
  (``--out`` is set to ``_out/NAME`` below) stays in the build folder, never in the source tree.
- sphinx-gallery runs a script without ``__file__``; :func:`reset_file` provides it (as a
  builtin, removed again after the script) so that the scripts find their scenario files.
- :func:`png_scraper` puts the PNG figures that a script wrote to its output folder into the page
  (the scripts close their matplotlib figures or draw on ``Figure`` objects, which the default
  matplotlib scraper does not see).
- Run times are not printed (``min_reported_time``), so that the pages do not change between builds.
"""
import builtins
import os
import shutil

#: extra command-line arguments per script (the defaults are already quick; see docs/index.rst)
ARGV = {
    "leaderless.py": ["--out", "_out/leaderless"],
    "leader_follower.py": ["--out", "_out/leader_follower"],
    "classic_mfac.py": ["--out", "_out/classic_mfac"],
    "robust_design.py": ["--out", "_out/robust_design"],
}

#: the figures shown per script, in this order (the first is the thumbnail); a script not listed
#: here shows every PNG it wrote
SHOW = {
    "leaderless.py": ("schemes.png", "resilient_outputs.png", "resilient_attacks.png",
                      "resilient_estimation.png", "mfac_outputs.png"),
    "leader_follower.py": ("schemes.png", "resilient_outputs.png", "resilient_attacks.png",
                           "resilient_estimation.png", "mfac_outputs.png"),
    "robust_design.py": ("tradeoff.png", "trajectories_xi.png", "convergence.png"),
}

_STAGE = None
_seen = {}


def stage(docs, root):
    """Copy examples/*.py, examples/scenarios and the gallery header to docs/_build/gallery-src."""
    global _STAGE
    src = os.path.join(root, "examples")
    dst = os.path.join(docs, "_build", "gallery-src")
    shutil.rmtree(dst, ignore_errors=True)
    os.makedirs(os.path.join(dst, "_out"))        # the parent of every --out of ARGV (a script may be run alone)
    for name in sorted(os.listdir(src)):
        path = os.path.join(src, name)
        if name.endswith(".py") and os.path.isfile(path):
            shutil.copy2(path, os.path.join(dst, name))
    if os.path.isdir(os.path.join(src, "scenarios")):
        shutil.copytree(os.path.join(src, "scenarios"), os.path.join(dst, "scenarios"))
    shutil.copy2(os.path.join(docs, "gallery_header.txt"), os.path.join(dst, "GALLERY_HEADER.rst"))
    _STAGE = dst
    return dst


def reset_argv(gallery_conf, script_vars):
    """The arguments a script gets (sys.argv[1:])."""
    return list(ARGV.get(os.path.basename(script_vars["src_file"]), []))


def reset_file(gallery_conf, fname, when):
    """``__file__`` for the script about to run (a builtin: module globals still win)."""
    if when == "before" and fname is not None:
        builtins.__file__ = os.path.join(_STAGE, os.path.basename(str(fname)))
    elif hasattr(builtins, "__file__"):
        del builtins.__file__


def png_scraper(block, block_vars, gallery_conf):
    """The PNG files written (or rewritten) in the script's output folder since the last call
    (those of :data:`SHOW` for the scripts listed there)."""
    from sphinx_gallery.scrapers import figure_rst

    name = os.path.basename(block_vars["src_file"])
    args = ARGV.get(name, [])
    if "--out" not in args:
        return ""
    out = os.path.join(_STAGE, args[args.index("--out") + 1])
    if not os.path.isdir(out):
        return ""
    new = []
    for fn in SHOW.get(name) or sorted(os.listdir(out)):
        path = os.path.join(out, fn)
        if fn.endswith(".png") and os.path.isfile(path):
            stamp = os.stat(path).st_mtime_ns
            if _seen.get(path) != stamp:
                _seen[path] = stamp
                new.append(path)
    images = []
    for path, target in zip(new, block_vars["image_path_iterator"]):
        shutil.copyfile(path, target)
        images.append(target)
    return figure_rst(images, gallery_conf["src_dir"])


def gallery_conf(docs, root):
    """The ``sphinx_gallery_conf`` dictionary."""
    src = stage(docs, root)
    return {
        "examples_dirs": [os.path.relpath(src, docs)],
        "gallery_dirs": ["gallery"],
        "filename_pattern": r"\.py$",          # execute every script
        "ignore_pattern": r"__init__\.py",
        "within_subsection_order": "FileNameSortKey",
        "reset_argv": "rmfac_gallery.reset_argv",
        "reset_modules": ("matplotlib", "rmfac_gallery.reset_file"),
        "reset_modules_order": "both",
        "image_scrapers": ("matplotlib", "rmfac_gallery.png_scraper"),
        "abort_on_example_error": True,
        "show_signature": False,               # no link to the sphinx-gallery site
        "download_all_examples": False,
        "min_reported_time": 10 ** 9,          # no run times in the pages (deterministic output)
        "write_computation_times": False,
        "remove_config_comments": True,
        "capture_repr": (),
        "line_numbers": False,
        "nested_sections": False,
        "copyfile_regex": "",
    }
