"""``make extension``: the installable extension zip, dist/umbra-<version>-<platform>.zip.

Umbra's rasterizer is compiled by numba, which a Blender install does not have, so the
zip carries the numba and llvmlite wheels of the versions this environment runs (and the
tests passed with), as Blender's extension manifest allows (``wheels``), for one platform
per zip: llvmlite alone is about 60 MB a platform, and Blender installs only what a zip's
``platforms`` names.
"""
import importlib.metadata
import os
import subprocess
import sys
import sysconfig
import tomllib
import zipfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ADDON = os.path.join(ROOT, "addon")
#: The wheels the extension carries: the compiled kernels' packages.
WHEEL_PACKAGES = ("numba", "llvmlite")
#: Blender's platform names, and the wheel platform tag pip asks for on each (Blender 4.2
#: to 5.0 all bundle Python 3.11).
PLATFORMS = {
    "linux-x64": "manylinux_2_28_x86_64",
    "windows-x64": "win_amd64",
    "macos-arm64": "macosx_14_0_arm64",
}
PYTHON = "3.11"


def manifest():
    with open(os.path.join(ADDON, "blender_manifest.toml"), "rb") as f:
        return tomllib.load(f)


def this_platform():
    """Blender's name for the platform this process runs on."""
    name = sysconfig.get_platform()
    if name.startswith("linux") and name.endswith("x86_64"):
        return "linux-x64"
    if name.startswith("win") and name.endswith("amd64"):
        return "windows-x64"
    if name.startswith("macosx") and name.endswith("arm64"):
        return "macos-arm64"
    raise ValueError(f"No extension build for this platform ({name}): build with --platform, one of "
                     f"{', '.join(PLATFORMS)}.")


def wheels(platform, cache_dir=None):
    """Paths of the numba and llvmlite wheels for ``platform``, the versions installed here,
    fetched once from the package index into ``cache_dir`` (build/wheels/<platform>)."""
    if platform not in PLATFORMS:
        raise ValueError(f"Unknown platform '{platform}': one of {', '.join(PLATFORMS)}.")
    cache_dir = cache_dir or os.path.join(ROOT, "build", "wheels", platform)
    os.makedirs(cache_dir, exist_ok=True)
    pins = [f"{p}=={importlib.metadata.version(p)}" for p in WHEEL_PACKAGES]

    def found():
        out = []
        for pin in pins:
            name, version = pin.split("==")
            hits = sorted(f for f in os.listdir(cache_dir) if f.startswith(f"{name}-{version}-") and f.endswith(".whl"))
            if hits:
                out.append(os.path.join(cache_dir, hits[0]))
        return out

    if len(found()) < len(pins):
        subprocess.run([sys.executable, "-m", "pip", "download", "--quiet", "--no-deps", "--only-binary=:all:",
                        "--python-version", PYTHON, "--platform", PLATFORMS[platform], "-d", cache_dir, *pins],
                       check=True)
    paths = found()
    if len(paths) < len(pins):
        raise RuntimeError(f"pip did not fetch every wheel of {', '.join(pins)} for {platform}")
    return paths


def _manifest_text(platform, wheel_names):
    """The add-on's manifest with the platform and its wheels named, before its tables."""
    text = open(os.path.join(ADDON, "blender_manifest.toml"), encoding="utf-8").read()
    extra = (f'platforms = ["{platform}"]\n'
             "wheels = [\n" + "".join(f'  "./wheels/{w}",\n' for w in wheel_names) + "]\n\n")
    table = text.find("\n[")
    return text[:table + 1] + extra + text[table + 1:] if table >= 0 else text + "\n" + extra


def build_zip(out_dir="dist", platform=None, wheel_dir=None):
    """Zip addon/ with its manifest at the archive root, as Blender's "Install from Disk"
    wants, and the compiled kernels' wheels for ``platform`` (this one by default) under
    ``wheels/``.  Returns the zip's path."""
    info = manifest()
    platform = platform or this_platform()
    carried = wheels(platform, wheel_dir)
    out_dir = os.path.join(ROOT, out_dir) if not os.path.isabs(out_dir) else out_dir
    os.makedirs(out_dir, exist_ok=True)
    path = os.path.join(out_dir, f"{info['id']}-{info['version']}-{platform}.zip")
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for folder, dirs, files in os.walk(ADDON):
            dirs[:] = sorted(d for d in dirs if d != "__pycache__")
            for name in sorted(files):
                if name.endswith((".pyc", ".pyo")) or name == "blender_manifest.toml":
                    continue
                full = os.path.join(folder, name)
                z.write(full, os.path.relpath(full, ADDON))
        z.writestr("blender_manifest.toml", _manifest_text(platform, [os.path.basename(w) for w in carried]))
        for wheel in carried:
            # Wheels are zips already: stored, not deflated again.
            z.write(wheel, f"wheels/{os.path.basename(wheel)}", compress_type=zipfile.ZIP_STORED)
    return path
