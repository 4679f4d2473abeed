"""The dependency set: pyproject's ranges, requirements-lock.txt and what is installed agree,
and the package declares exactly the third-party packages its code uses. The optional
`reference` extra (hpp-bezier-com-traj) has its own lock, requirements-reference-lock.txt, and
may be imported only by feasibility/reference.py."""

from __future__ import annotations

import ast
import importlib.metadata as metadata
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from packaging.markers import default_environment
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

ROOT = Path(__file__).resolve().parents[1]
LOCK = ROOT / "requirements-lock.txt"
REFERENCE_LOCK = ROOT / "requirements-reference-lock.txt"
# The reference extra's Python modules (hpp-bezier-com-traj and what it imports), and the one
# module allowed to import them (in a child process, see its doc).
REFERENCE_MODULES = {"hpp_bezier_com_traj", "hpp_centroidal_dynamics", "ndcurves"}
# The record extra's modules (PyAV, usd-core) and the only files that may import them.
RECORD_MODULES = {"av": "av", "pxr": "usd-core"}
RECORD_IMPORTERS = {"controller/video.py", "controller/record.py"}
REFERENCE_IMPORTER = "feasibility/reference.py"

# Runtime dependencies that no module imports by name: the code reaches them through another package.
USED_THROUGH_ANOTHER_PACKAGE = {
    "onnx": "torch.onnx.export writes the model with it (learning/export.py)",
    "tensorboard": "torch.utils.tensorboard.SummaryWriter (learning/trainer.py)",
}
# Requirements that only a CUDA build of torch brings: the lock, made with the CPU build, leaves them
# to the GPU machine's torch.
CUDA_TORCH_ONLY_PREFIXES = ("nvidia-", "triton", "cuda-")


def _lock_pins(lock: Path = LOCK) -> dict[str, Version]:
    pins: dict[str, Version] = {}
    for line in lock.read_text().splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        name, sep, version = line.partition("==")
        assert sep and ";" not in line, f"{lock.name}: {line!r} is not an exact pin NAME==VERSION"
        key = canonicalize_name(name)
        assert key not in pins, f"{lock.name} pins {name} twice"
        pins[key] = Version(version)
    return pins


def _declared() -> tuple[list[Requirement], list[Requirement]]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    return ([Requirement(r) for r in project["dependencies"]],
            [Requirement(r) for r in project["optional-dependencies"]["test"]])


def _declared_reference() -> list[Requirement]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    return [Requirement(r) for r in project["optional-dependencies"]["reference"]]


def _reference_installed() -> bool:
    try:
        metadata.version("hpp-bezier-com-traj")
    except metadata.PackageNotFoundError:
        return False
    return True


def _skip_without_reference() -> None:
    if _reference_installed():
        return
    reason = "the reference extra is not installed (pip install -c requirements-lock.txt -c requirements-reference-lock.txt -e \".[reference]\")"
    if os.environ.get("DEEPGAIT_REQUIRE_REFERENCE") == "1":
        pytest.fail(f"DEEPGAIT_REQUIRE_REFERENCE=1 but {reason}")
    pytest.skip(reason)


def _requirement_tree(extra: str) -> dict[str, str]:
    """Every distribution installed deepgait-warp[extra] requires, directly or not (canonical
    name -> the distribution that requires it), CUDA-only torch requirements left out."""
    env = default_environment()
    todo, seen = [("deepgait-warp", {extra})], {}
    while todo:
        name, extras = todo.pop()
        for text in metadata.requires(name) or []:
            req = Requirement(text)
            if req.marker is not None and not any(req.marker.evaluate({**env, "extra": e}) for e in extras | {""}):
                continue
            key = canonicalize_name(req.name)
            if key in seen or key.startswith(CUDA_TORCH_ONLY_PREFIXES):
                continue
            seen[key] = name
            todo.append((key, set(req.extras)))
    return seen


def test_every_declared_dependency_is_locked_inside_its_range():
    pins = _lock_pins()
    runtime, test = _declared()
    for req in runtime + test:
        pin = pins.get(canonicalize_name(req.name))
        assert pin is not None, f"{req.name} is declared in pyproject.toml but not pinned in requirements-lock.txt"
        assert req.specifier.contains(pin, prereleases=True), (
            f"requirements-lock.txt pins {req.name}=={pin}, outside pyproject's {req}: run scripts/update_lock.sh")
    assert "deepgait-warp" not in pins, "the lock must not pin the project itself"


def test_the_reference_lock_pins_the_extra_inside_its_range_and_apart_from_the_main_lock():
    pins, main = _lock_pins(REFERENCE_LOCK), _lock_pins()
    for req in _declared_reference():
        pin = pins.get(canonicalize_name(req.name))
        assert pin is not None, f"{req.name} is in the reference extra but not pinned in {REFERENCE_LOCK.name}"
        assert req.specifier.contains(pin, prereleases=True), (
            f"{REFERENCE_LOCK.name} pins {req.name}=={pin}, outside pyproject's {req}: run scripts/update_lock.sh")
    both = sorted(set(pins) & set(main))
    assert not both, f"pinned in both locks (the reference lock holds only the extra's additions): {both}"
    assert "deepgait-warp" not in pins, "the lock must not pin the project itself"


def test_the_installed_reference_is_the_locked_one_and_its_tree_is_covered():
    """With the reference installed (CI's slow stage): its versions are the lock's, nothing in its tree floats."""
    _skip_without_reference()
    pins, main = _lock_pins(REFERENCE_LOCK), _lock_pins()
    wrong = []
    for name, pin in pins.items():
        try:
            installed = Version(metadata.version(name))
        except metadata.PackageNotFoundError:
            wrong.append(f"{name}: not installed (lock: {pin})")
            continue
        if installed != pin:
            wrong.append(f"{name}: {installed} installed, lock: {pin}")
    assert not wrong, f"installed packages differ from {REFERENCE_LOCK.name}:\n  " + "\n  ".join(wrong)
    tree = _requirement_tree("reference")
    unpinned = [f"{name} (required by {by})" for name, by in tree.items() if name not in pins and name not in main]
    assert not unpinned, "not pinned in either lock: " + ", ".join(sorted(unpinned))
    assert canonicalize_name("hpp-bezier-com-traj") in tree


def test_installed_versions_are_the_locked_ones():
    wrong = []
    for name, pin in _lock_pins().items():
        try:
            installed = Version(metadata.version(name))
        except metadata.PackageNotFoundError:
            wrong.append(f"{name}: not installed (lock: {pin})")
            continue
        if Version(installed.public) != pin:  # torch 2.13.0+cpu is the lock's 2.13.0
            wrong.append(f"{name}: {installed} installed, lock: {pin}")
    assert not wrong, ("installed packages differ from requirements-lock.txt (install with "
                       "`pip install -c requirements-lock.txt ...`, README):\n  " + "\n  ".join(wrong))


def test_the_lock_covers_everything_the_package_pulls_in():
    """Walk the installed requirement tree of deepgait-warp[test]: nothing in it floats."""
    pins = _lock_pins()
    tree = _requirement_tree("test")
    unpinned = [f"{name} (required by {by})" for name, by in tree.items() if name not in pins]
    assert not unpinned, "not pinned in requirements-lock.txt: " + ", ".join(sorted(unpinned))
    assert len(tree) >= 40  # the walk reached the transitive dependencies, not only the direct ones


def test_pip_finds_no_broken_requirement():
    result = subprocess.run([sys.executable, "-m", "pip", "check"], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def _third_party_imports(folder: Path) -> dict[str, set[str]]:
    """Top-level module name -> files importing it (absolute imports only, stdlib and project left out)."""
    found: dict[str, set[str]] = {}
    for path in folder.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split(".")[0]
                if top not in sys.stdlib_module_names and top not in ("deepgait_warp", "__future__", "toy_env") \
                        and not top.startswith("test_"):
                    found.setdefault(top, set()).add(path.relative_to(folder).as_posix())
    return found


def _distributions_providing(module: str) -> set[str]:
    """Distributions that install top-level ``module``; also those that put it under a prefix of
    their own (cmeel packages such as proxsuite live in site-packages/cmeel.prefix/...)."""
    dists = set(metadata.packages_distributions().get(module, ()))
    if not dists:
        for dist in metadata.distributions():
            for file in dist.files or ():
                parts = file.parts
                if (len(parts) >= 2 and parts[-2] == module and parts[-1] == "__init__.py") or \
                        (len(parts) >= 1 and parts[-1].split(".")[0] == module and parts[-1].endswith((".py", ".so"))
                         and "site-packages" in parts[:-1]):
                    dists.add(dist.metadata["Name"])
                    break
    return {canonicalize_name(d) for d in dists}


def _undeclared_and_used(folder: Path, declared: set[str], skip: set[str] = frozenset(),
                         ) -> tuple[dict[str, list[str]], set[str]]:
    """Imported modules that no declared distribution provides, and the declared distributions used
    (modules in ``skip`` are checked elsewhere: the reference extra's)."""
    undeclared, used = {}, set()
    for module, files in _third_party_imports(folder).items():
        if module in skip:
            continue
        providers = _distributions_providing(module)
        assert providers, f"{module} (imported by {sorted(files)}) belongs to no installed package"
        if providers & declared:
            used |= providers & declared
        else:
            undeclared[f"{module} ({', '.join(sorted(providers))})"] = sorted(files)
    return undeclared, used


def _reference_imports(folder: Path) -> dict[str, set[str]]:
    """The reference extra's modules imported under ``folder`` -> the files importing them."""
    return {m: f for m, f in _third_party_imports(folder).items() if m in REFERENCE_MODULES}


def test_only_reference_py_imports_the_reference_and_it_is_declared_in_the_extra():
    found = _reference_imports(ROOT / "deepgait_warp")
    assert found, f"{REFERENCE_IMPORTER} imports none of {sorted(REFERENCE_MODULES)}: update REFERENCE_MODULES"
    elsewhere = {m: sorted(f - {REFERENCE_IMPORTER}) for m, f in found.items() if f - {REFERENCE_IMPORTER}}
    assert not elsewhere, f"only {REFERENCE_IMPORTER} may import the reference library (an optional extra): {elsewhere}"
    assert not _reference_imports(ROOT / "tests"), "tests reach the reference through feasibility/reference.py"
    assert [canonicalize_name(r.name) for r in _declared_reference()] == ["hpp-bezier-com-traj"]
    if _reference_installed():  # then its modules must come from the extra's tree (its lock)
        reference_tree = set(_lock_pins(REFERENCE_LOCK))
        for module in found:
            providers = _distributions_providing(module)
            assert providers and providers <= reference_tree, f"{module} is provided by {providers}, not the extra"


def test_the_record_extra_declares_what_the_recorders_import():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    declared = {canonicalize_name(Requirement(r).name) for r in project["optional-dependencies"]["record"]}
    found = {m: f for m, f in _third_party_imports(ROOT / "deepgait_warp").items() if m in RECORD_MODULES}
    assert set(found) == set(RECORD_MODULES), f"the recorders import {sorted(found)}; update RECORD_MODULES"
    elsewhere = {m: sorted(f - RECORD_IMPORTERS) for m, f in found.items() if f - RECORD_IMPORTERS}
    assert not elsewhere, f"only {sorted(RECORD_IMPORTERS)} may import the record extra's modules: {elsewhere}"
    assert declared == {canonicalize_name(d) for d in RECORD_MODULES.values()}
    record_lock = _lock_pins(ROOT / "requirements-record-lock.txt")
    assert set(record_lock) == declared, f"requirements-record-lock.txt pins {sorted(record_lock)}"
    assert not set(record_lock) & set(_lock_pins(LOCK)), "the record lock repeats a package of the main lock"


def test_the_package_declares_what_it_imports_and_imports_what_it_declares():
    runtime, test = _declared()
    declared = {canonicalize_name(r.name) for r in runtime}
    undeclared, used = _undeclared_and_used(ROOT / "deepgait_warp", declared,
                                            skip=REFERENCE_MODULES | set(RECORD_MODULES))
    assert not undeclared, f"imported but not declared in pyproject's dependencies: {undeclared}"
    unused = declared - used - set(USED_THROUGH_ANOTHER_PACKAGE)
    assert not unused, f"declared in pyproject's dependencies but used by no module: {sorted(unused)}"
    assert not declared & {canonicalize_name(r.name) for r in test}, "a package is both a dependency and test-only"


def test_the_tests_import_only_declared_packages():
    runtime, test = _declared()
    declared = {canonicalize_name(r.name) for r in runtime + test}
    undeclared, used = _undeclared_and_used(ROOT / "tests", declared)
    assert not undeclared, f"the tests import packages the test extra does not declare: {undeclared}"
    test_only = {canonicalize_name(r.name) for r in test}
    assert test_only <= used, f"declared in the test extra but imported by no test: {test_only - used}"
