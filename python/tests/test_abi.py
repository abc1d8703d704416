"""The ctypes layer against the generated header, versions, and a library of another ABI."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import textwrap

import pytest

import photofuse
from photofuse import _lib

from conftest import REPO

HEADER = (REPO / "include" / "photofuse.h").read_text()

_C_TO_CTYPES = {
    "uint32_t": "c_uint", "double": "c_double", "bool": "c_bool", "size_t": "c_ulong",
    "const void *": "c_void_p", "const uint8_t *": "c_void_p", "pf_distortion_model": "c_uint",
    "struct pf_similarity": "pf_similarity", "uint64_t": "c_ulong",
}


def header_struct(name):
    m = re.search(r"typedef struct %s \{(.*?)\} %s;" % (name, name), HEADER, re.S)
    assert m, f"struct {name} not in the header"
    body = re.sub(r"/\*\*.*?\*/", "", m.group(1), flags=re.S)
    fields = []
    for line in body.split(";"):
        line = " ".join(line.split())
        if not line:
            continue
        mm = re.match(r"(.*?)\s*\b(\w+)(\[(\d+)\])?$", line)
        ty, fname, _, count = mm.groups()
        fields.append((fname, ty.strip(), int(count) if count else None))
    return fields


@pytest.mark.parametrize(
    "cls",
    [_lib.pf_camera, _lib.pf_points, _lib.pf_similarity, _lib.pf_projection_params, _lib.pf_image_view,
     _lib.pf_icp_params, _lib.pf_icp_result, _lib.pf_texture_params, _lib.pf_texture_result],
)
def test_structs_match_the_header(cls):
    want = header_struct(cls.__name__)
    got = cls._fields_
    assert [f for f, _, _ in want] == [f for f, _ in got], cls.__name__
    for (fname, cty, count), (_, pyty) in zip(want, got):
        base = getattr(pyty, "_type_", pyty) if count else pyty
        if count:
            assert pyty._length_ == count, f"{cls.__name__}.{fname}"
        assert base.__name__ == _C_TO_CTYPES[cty], f"{cls.__name__}.{fname}: {cty} vs {base.__name__}"


def test_every_header_function_is_declared():
    names = re.findall(r"^[\w ]+?\**\s*\b(pf_\w+)\(", HEADER, re.M)
    assert set(names) == set(_lib.SIGNATURES), set(names) ^ set(_lib.SIGNATURES)


def test_versions():
    abi = int(re.search(r"#define PF_ABI_VERSION (\d+)", HEADER).group(1))
    assert photofuse.ABI_VERSION == abi == photofuse.abi_version
    version = re.search(r'#define PF_VERSION_STRING "([^"]+)"', HEADER).group(1)
    assert photofuse.__version__ == version
    cargo = re.search(r'^version = "([^"]+)"', (REPO / "Cargo.toml").read_text(), re.M).group(1)
    assert photofuse.__version__ == cargo


@pytest.fixture(scope="module")
def other_abi_library(tmp_path_factory):
    """A shared library that says it is photofuse 9.9.9 with ABI version ABI_VERSION + 1."""
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        if os.environ.get("CI"):
            pytest.fail("no C compiler (cc) to build a library of another ABI version")
        pytest.skip("no C compiler (cc) to build a library of another ABI version: install one (apt-get install gcc)")
    d = tmp_path_factory.mktemp("abi")
    src = d / "other.c"
    src.write_text(textwrap.dedent(f"""
        #include <stdint.h>
        uint32_t pf_abi_version(void) {{ return {photofuse.ABI_VERSION + 1}; }}
        const char *pf_version_string(void) {{ return "9.9.9"; }}
    """))
    so = d / "libphotofuse_other.so"
    subprocess.run([cc, "-shared", "-fPIC", "-o", str(so), str(src)], check=True)
    return so


def test_a_library_of_another_abi_is_refused(other_abi_library):
    with pytest.raises(photofuse.LibraryVersionError) as e:
        _lib.load_library(str(other_abi_library))
    msg = str(e.value)
    assert f"ABI version {photofuse.ABI_VERSION + 1}" in msg and "9.9.9" in msg
    assert f"needs ABI version {photofuse.ABI_VERSION}" in msg
    assert isinstance(e.value, ImportError)


def test_import_refuses_it_too(other_abi_library):
    r = subprocess.run(
        [sys.executable, "-c", "import photofuse"],
        capture_output=True, text=True, env={**os.environ, "PHOTOFUSE_LIBRARY": str(other_abi_library)},
    )
    assert r.returncode != 0
    assert "LibraryVersionError" in r.stderr and f"ABI version {photofuse.ABI_VERSION + 1}" in r.stderr, r.stderr


def test_a_library_that_is_not_photofuse(tmp_path):
    libm = shutil.which("true")  # any file that is not a photofuse library
    with pytest.raises(ImportError, match="could not load|not a photofuse library"):
        _lib.load_library(libm)


def test_the_loaded_library_is_the_packaged_one():
    assert os.path.isfile(photofuse.library_path)
    if not os.environ.get("PHOTOFUSE_LIBRARY"):
        package = os.path.dirname(os.path.abspath(photofuse.__file__))
        assert os.path.abspath(photofuse.library_path).startswith(package + os.sep), photofuse.library_path
