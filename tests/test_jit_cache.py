"""A compiled function whose callee's file changed runs the new callee, not numba's cached one."""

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


def _run(tmp_path, mode):
    out = subprocess.run([sys.executable, "-c", RUN, str(tmp_path), mode], capture_output=True, text=True, check=True)
    return float(out.stdout)


def test_a_changed_callee_is_compiled_again(tmp_path):
    pkg = tmp_path / "lawpkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "caller.py").write_text(CALLER)
    (pkg / "callee.py").write_text(CALLEE.format(k=3.0))
    assert _run(tmp_path, "clear") == 7.0
    (pkg / "callee.py").write_text(CALLEE.format(k=5.0))
    # numba alone keys the caller's cache on caller.py, which did not change
    assert _run(tmp_path, "clear") == 11.0
    assert (pkg / "__pycache__" / STAMP_NAME).exists()


def test_an_unchanged_tree_keeps_its_cache(tmp_path):
    (tmp_path / "m.py").write_text("X = 1\n")
    assert clear_stale(tmp_path)
    cached = tmp_path / "__pycache__" / "m.f-1.py311.1.nbc"
    cached.write_bytes(b"code")
    assert not clear_stale(tmp_path)
    assert cached.exists()
