"""A compiled function whose callee's file changed runs the new callee, not numba's cached one."""

import os
import subprocess
import sys
import textwrap

from relev.jit_cache import STAMP_NAME, clear_stale

CALLEE = "import numba as nb\n\n\n@nb.njit(cache=True)\ndef gain(x):\n    return {k} * x\n"
CALLER = textwrap.dedent(
    """
    import numba as nb
    from lawpkg.callee import gain


    @nb.njit(cache=True)
    def step(x):
        return gain(x) + 1.0
    """
)
RUN = textwrap.dedent(
    """
    import sys
    from pathlib import Path
    sys.path.insert(0, sys.argv[1])
    if sys.argv[2] == "clear":
        from relev.jit_cache import clear_stale
        clear_stale(Path(sys.argv[1]) / "lawpkg")
    from lawpkg.caller import step
    print(step(2.0))
    """
)


def _run(tmp_path, mode, env=None):
    out = subprocess.run(
        [sys.executable, "-c", RUN, str(tmp_path), mode],
        capture_output=True,
        text=True,
        check=True,
        env=None if env is None else {**os.environ, **env},
    )
    return float(out.stdout)


def _package(tmp_path):
    pkg = tmp_path / "lawpkg"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "caller.py").write_text(CALLER)
    (pkg / "callee.py").write_text(CALLEE.format(k=3.0))
    return pkg


def test_a_changed_callee_is_compiled_again(tmp_path):
    pkg = _package(tmp_path)
    assert _run(tmp_path, "clear") == 7.0
    (pkg / "callee.py").write_text(CALLEE.format(k=5.0))
    # numba alone keys the caller's cache on caller.py, which did not change
    assert _run(tmp_path, "clear") == 11.0
    assert (pkg / "__pycache__" / STAMP_NAME).exists()


def test_a_cache_under_numba_cache_dir_is_cleared_too(tmp_path):
    """numba writes to ``NUMBA_CACHE_DIR`` when it is set (and to its user-wide directory when
    ``__pycache__`` cannot be written): the stale code there is found as well."""
    pkg = _package(tmp_path / "src")
    env = {"NUMBA_CACHE_DIR": str(tmp_path / "numba-cache")}
    assert _run(tmp_path / "src", "clear", env) == 7.0
    assert not list(pkg.glob("__pycache__/*.nbi")) and list((tmp_path / "numba-cache").rglob("*.nbi"))
    (pkg / "callee.py").write_text(CALLEE.format(k=5.0))
    assert _run(tmp_path / "src", "keep", env) == 7.0  # what numba alone runs
    assert _run(tmp_path / "src", "clear", env) == 11.0
    assert list((tmp_path / "numba-cache").rglob(STAMP_NAME))


def test_an_unchanged_tree_keeps_its_cache(tmp_path):
    (tmp_path / "m.py").write_text("X = 1\n")
    assert clear_stale(tmp_path)
    cached = tmp_path / "__pycache__" / "m.f-1.py311.1.nbc"
    cached.write_bytes(b"code")
    assert not clear_stale(tmp_path)
    assert cached.exists()
