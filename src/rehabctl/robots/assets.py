"""Robot description files shipped by the ``example-robot-data`` distribution, without its loader.

``example-robot-data`` installs its URDFs and meshes as package data under
``<site-packages>/cmeel.prefix/share/example-robot-data/robots/``. Its Python loader
(``example_robot_data``) imports Pinocchio, which rehabctl does not need, so the files are
located through the distribution's installed-file record (``importlib.metadata``) instead, with a
search of the site-packages folders as a fallback. Nothing is downloaded, ever.

URDFs name their meshes with ROS package URIs (``package://example-robot-data/robots/...``);
:func:`resolve_package_uris` rewrites them to absolute paths so MuJoCo can read them, and
:func:`urdf_spec` turns a URDF into an editable :class:`mujoco.MjSpec`.
"""

from __future__ import annotations

import importlib.metadata
import re
import site
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import mujoco

from ..errors import ParameterError, RehabctlError

DISTRIBUTION = "example-robot-data"
_SHARE = ("cmeel.prefix", "share", "example-robot-data", "robots")
_PACKAGE_URI = re.compile(r"package://([^/\s\"']+)/([^\s\"'<>]*)")


class AssetNotFoundError(RehabctlError, FileNotFoundError):
    """A robot description file (or the package that ships it) is not installed."""


@cache
def robots_dir() -> Path:
    """Absolute path of example-robot-data's ``robots/`` folder (``*_description`` folders).

    Returns:
        The resolved folder (cached after the first call).

    Raises:
        AssetNotFoundError: the distribution ``example-robot-data`` is not installed, or its
            files are not where its install record says (install it with
            ``pip install example-robot-data``).
    """
    candidates: list[Path] = []
    try:
        dist = importlib.metadata.distribution(DISTRIBUTION)
    except importlib.metadata.PackageNotFoundError:
        dist = None
    if dist is not None:
        for f in dist.files or ():
            parts = f.parts
            if len(parts) > len(_SHARE) and parts[: len(_SHARE)] == _SHARE:
                candidates.append(Path(dist.locate_file(Path(*_SHARE))))
                break
    roots = [*site.getsitepackages(), site.getusersitepackages(), *sys.path]
    candidates.extend(Path(r, *_SHARE) for r in roots if r)
    for c in candidates:
        if c.is_dir():
            return c.resolve()
    where = "is not installed" if dist is None else f"(version {dist.version}) has no robots/"
    raise AssetNotFoundError(
        f"the Python distribution {DISTRIBUTION!r} {where}; rehabctl reads its URDFs and meshes "
        f"from <site-packages>/{'/'.join(_SHARE)}. Install it with "
        f"`pip install {DISTRIBUTION}` (its Pinocchio-based loader is not needed)."
    )


def asset_path(relative: str | Path) -> Path:
    """Absolute path of a file below ``robots_dir()``.

    Args:
        relative: Path relative to :func:`robots_dir`, e.g.
            ``"panda_description/urdf/x.urdf"``; not absolute, no ``..``.

    Returns:
        The absolute path of the existing file.

    Raises:
        AssetNotFoundError: the file does not exist (the message lists the folder's
            ``*_description`` entries when the first path component is wrong).
    """
    rel = Path(relative)
    if rel.is_absolute() or ".." in rel.parts:
        raise ParameterError(
            f"'relative' must be a path inside example-robot-data's robots/ folder, got {relative!r}"
        )
    root = robots_dir()
    path = root / rel
    if not path.is_file():
        known = sorted(p.name for p in root.iterdir() if p.is_dir())
        hint = "" if (root / rel.parts[0]).is_dir() else f"; available folders: {known}"
        raise AssetNotFoundError(f"no file {str(rel)!r} in {root}{hint}")
    return path


def resolve_package_uris(text: str) -> str:
    """``text`` with every ``package://PKG/REST`` URI replaced by an absolute file path.

    ``PKG`` is either ``example-robot-data`` (``REST`` then starts with ``robots/``) or the name of
    a folder in :func:`robots_dir` (e.g. ``panda_description``). The files themselves are not
    checked here: MuJoCo reports a missing mesh when it needs one (visual ``.dae`` meshes are
    discarded before that).

    Args:
        text: The text of a URDF (or any text containing ``package://`` URIs).

    Returns:
        The text with the URIs replaced.

    Raises:
        AssetNotFoundError: a URI names a package that example-robot-data does not ship.
    """
    root = robots_dir()

    def repl(m: re.Match[str]) -> str:
        pkg, rest = m.group(1), m.group(2)
        if pkg == DISTRIBUTION:
            return str(root.parent / rest)
        if (root / pkg).is_dir():
            return str(root / pkg / rest)
        raise AssetNotFoundError(
            f"cannot resolve {m.group(0)!r}: package {pkg!r} is neither {DISTRIBUTION!r} nor a "
            f"folder of {root}"
        )

    return _PACKAGE_URI.sub(repl, text)


@dataclass(frozen=True)
class UrdfJointLimit:
    """The ``<limit>`` of one URDF joint: position range [rad or m], effort [N·m or N],
    velocity [rad/s or m/s]. Missing attributes are ``None``."""

    joint_type: str
    lower: float | None
    upper: float | None
    effort: float | None
    velocity: float | None


def urdf_joint_limits(relative: str | Path) -> dict[str, UrdfJointLimit]:
    """The joints of a URDF (in file order) with their ``<limit>`` attributes, read from the XML.

    This is the source of the torque limits of the robot loaders: they are the URDF's
    ``effort`` values, not numbers typed into rehabctl.

    Args:
        relative: Path of the URDF below :func:`robots_dir`.

    Returns:
        Joint name → :class:`UrdfJointLimit` (position range [rad or m], effort [N·m or N],
        velocity [rad/s or m/s]; ``None`` where the URDF has no such attribute).
    """
    root = ET.parse(asset_path(relative)).getroot()
    out: dict[str, UrdfJointLimit] = {}
    for j in root.findall("joint"):  # not the <joint> references inside <transmission>
        lim = j.find("limit")

        def attr(name: str, lim: ET.Element | None = lim) -> float | None:
            value = None if lim is None else lim.get(name)
            return None if value is None else float(value)

        out[j.get("name", "")] = UrdfJointLimit(
            joint_type=j.get("type", ""),
            lower=attr("lower"),
            upper=attr("upper"),
            effort=attr("effort"),
            velocity=attr("velocity"),
        )
    return out


def urdf_spec(
    relative: str | Path,
    *,
    discard_visual: bool = True,
    fuse_static: bool = False,
) -> mujoco.MjSpec:
    """Parse a URDF of example-robot-data into a :class:`mujoco.MjSpec` (not yet compiled).

    Mesh URIs are resolved first (:func:`resolve_package_uris`) and a ``<mujoco><compiler/>``
    element is set in the URDF so that MuJoCo's URDF importer keeps full mesh paths
    (``strippath="false"``) and, by default, keeps the bodies of fixed joints as separate static
    bodies (``fusestatic="false"``), so frames such as ``panda_link8`` or ``tool0`` stay
    addressable. ``discard_visual=False`` also imports the ``<visual>`` meshes (as non-colliding,
    massless geoms in group 1); MuJoCo reads STL/OBJ, not the ``.dae`` visuals of the Panda/UR.

    Args:
        relative: path below :func:`robots_dir`, e.g. ``"ur_description/urdf/ur10_robot.urdf"``.
        discard_visual: drop ``<visual>`` elements (MuJoCo's URDF default).
        fuse_static: merge bodies without joints into their parents (MuJoCo's URDF default).

    Returns:
        The spec, with ``modelfiledir`` set to the URDF's folder.
    """
    path = asset_path(relative)
    root = ET.fromstring(resolve_package_uris(path.read_text(encoding="utf-8")))
    if root.tag != "robot":
        raise ParameterError(f"{str(relative)!r} is not a URDF (root element <{root.tag}>)")
    ext = root.find("mujoco")
    if ext is None:
        ext = ET.Element("mujoco")
        root.insert(0, ext)
    comp = ext.find("compiler")
    if comp is None:
        comp = ET.SubElement(ext, "compiler")
    comp.set("strippath", "false")
    comp.set("discardvisual", str(bool(discard_visual)).lower())
    comp.set("fusestatic", str(bool(fuse_static)).lower())
    spec = mujoco.MjSpec.from_string(ET.tostring(root, encoding="unicode"))
    spec.modelfiledir = str(path.parent)
    return spec
