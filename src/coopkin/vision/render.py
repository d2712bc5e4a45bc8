"""MuJoCo's own OpenGL renderer as a depth sensor, headless on EGL (Mesa's llvmpipe where there is no
GPU): a pinhole camera set as the OpenGL frustum from :class:`Intrinsics` (focal lengths and
principal point, non-square pixels included), the depth along the optical axis [m] from the depth
buffer, the geom each pixel shows (segmentation), and the incidence angle of each pixel's ray from the
depth image's own surface normals."""

from __future__ import annotations

import sys
from typing import NamedTuple

import mujoco
import numpy as np
from numba import njit, prange

from ..errors import ConfigError, CoopkinError
from .camera import Intrinsics

#: Debian packages MuJoCo's EGL rendering needs on a machine without a GPU driver.
EGL_PACKAGES = "libegl1 libegl-mesa0 libgl1-mesa-dri"
#: The OpenGL near plane [m]: well inside any depth camera's minimum range.
NEAR = 0.05
#: Facets of the drawn capsules, cylinders, spheres and ellipsoids (slices around, stacks along):
#: within 1.2 mm of a 6 cm radius (boxes and meshes are exact), at two thirds of the cost of
#: MuJoCo's default 28 x 16 on llvmpipe.
SLICES, STACKS = 16, 8
#: MuJoCo's categories of scene elements drawn: the static ones (welded to the world), the moving
#: ones, both.
_STATIC, _DYNAMIC = int(mujoco.mjtCatBit.mjCAT_STATIC), int(mujoco.mjtCatBit.mjCAT_DYNAMIC)
_ALL = _STATIC | _DYNAMIC


class RendererUnavailable(CoopkinError):
    """No headless OpenGL (EGL) context could be made."""


class Window(NamedTuple):
    """A part of an image: ``height`` rows from ``row`` and ``width`` columns from ``col`` [px]."""

    row: int
    col: int
    height: int
    width: int

    @property
    def slices(self) -> tuple[slice, slice]:
        """The window's rows and columns, to index an (H, W) image."""
        return slice(self.row, self.row + self.height), slice(self.col, self.col + self.width)

    def intrinsics(self, K: Intrinsics) -> Intrinsics:
        """The pinhole camera that sees exactly this part of ``K``'s image."""
        if not (self.height > 0 and self.width > 0 and self.row >= 0 and self.col >= 0
                and self.row + self.height <= K.height and self.col + self.width <= K.width):
            raise ConfigError(f"window {tuple(self)} (row, col, height, width) is not inside the "
                              f"{K.width}x{K.height} image")
        return Intrinsics(self.width, self.height, K.fx, K.fy, K.cx - self.col, K.cy - self.row,
                          K.z_min, K.z_max)

    def strided(self, stride: int) -> Window:
        """The window in an image of every ``stride``-th pixel (pixel k there is pixel stride k
        here), covering this one."""
        r, c = self.row // stride, self.col // stride
        r1, c1 = -(-(self.row + self.height) // stride), -(-(self.col + self.width) // stride)
        return Window(r, c, r1 - r, c1 - c)


def window_around(K: Intrinsics, p_camera: np.ndarray, radius: float, margin_px: int = 0) -> Window | None:
    """The part of ``K``'s image a sphere of ``radius`` [m] at ``p_camera`` [m] (camera frame)
    projects into, widened by ``margin_px``, clipped to the image; None when the sphere reaches
    behind the near plane (no bounded window) or projects outside the image."""
    x, y, z = (float(v) for v in p_camera)
    if not z - radius > NEAR:
        return None
    h_u, h_v = K.fx * radius / (z - radius) + margin_px, K.fy * radius / (z - radius) + margin_px
    u, v = K.fx * x / z + K.cx, K.fy * y / z + K.cy
    c0, c1 = max(int(np.floor(u - h_u)), 0), min(int(np.ceil(u + h_u)) + 1, K.width)
    r0, r1 = max(int(np.floor(v - h_v)), 0), min(int(np.ceil(v + h_v)) + 1, K.height)
    return Window(r0, c0, r1 - r0, c1 - c0) if r1 > r0 and c1 > c0 else None


def _gl_context(width: int, height: int):
    try:
        from mujoco.egl import GLContext

        ctx = GLContext(width, height)
    except Exception as err:  # ImportError, OSError or an EGL error, depending on what is missing
        raise RendererUnavailable(
            f"MuJoCo's headless renderer needs EGL ({type(err).__name__}: {err}); on Debian install "
            f"{EGL_PACKAGES} (scripts/setup.sh does), and leave PYOPENGL_PLATFORM unset or 'egl'") from err
    ctx.make_current()
    return ctx


def _gl_api():
    """PyOpenGL's GL module (imported after :mod:`mujoco.egl` has chosen the EGL platform)."""
    from OpenGL import GL

    return GL


class DepthRenderer:
    """Depth images (and the geom of each pixel) of ``mj_model`` through a pinhole camera ``K``,
    from any pose. One pixel is one sample at its centre (no multisampling); beyond ``far`` [m]
    (default twice ``K.z_max``) nothing is seen."""

    def __init__(self, mj_model: mujoco.MjModel, K: Intrinsics, far: float | None = None) -> None:
        self.model, self.K = mj_model, K
        self.near, self.far = NEAR, float(far if far is not None else 2.0 * K.z_max)
        if not self.far > NEAR:
            raise ConfigError(f"the renderer's far plane must lie beyond its near plane {NEAR} m, got {far}")
        self._gl = _gl_context(K.width, K.height)
        g, q = mj_model.vis.global_, mj_model.vis.quality  # the context's own settings; restored after
        saved = (g.offwidth, g.offheight, q.offsamples, q.numslices, q.numstacks)
        g.offwidth, g.offheight = max(saved[0], K.width), max(saved[1], K.height)
        q.offsamples, q.numslices, q.numstacks = 0, SLICES, STACKS
        try:
            self._con = mujoco.MjrContext(mj_model, mujoco.mjtFontScale.mjFONTSCALE_100)
        finally:
            g.offwidth, g.offheight, q.offsamples, q.numslices, q.numstacks = saved
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._con)
        self._con.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR  # reversed z: 1 at near, 0 at far
        self._scene = mujoco.MjvScene(mj_model, maxgeom=max(100, 2 * mj_model.ngeom))
        for flag in (mujoco.mjtRndFlag.mjRND_SHADOW, mujoco.mjtRndFlag.mjRND_REFLECTION,
                     mujoco.mjtRndFlag.mjRND_SKYBOX, mujoco.mjtRndFlag.mjRND_FOG):
            self._scene.flags[flag] = 0
        self._scene.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 1
        self._scene.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 1
        self._api = GL = _gl_api()
        # depth images are drawn into a framebuffer of one float depth buffer (no colour, no
        # stencil): read back as it is; MuJoCo's own (colour + depth-stencil) serves the geom ids
        self._depth_fbo, self._depth_rb = GL.glGenFramebuffers(1), GL.glGenRenderbuffers(1)
        GL.glBindRenderbuffer(GL.GL_RENDERBUFFER, self._depth_rb)
        GL.glRenderbufferStorage(GL.GL_RENDERBUFFER, GL.GL_DEPTH_COMPONENT32F, K.width, K.height)
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, self._depth_fbo)
        GL.glFramebufferRenderbuffer(GL.GL_FRAMEBUFFER, GL.GL_DEPTH_ATTACHMENT, GL.GL_RENDERBUFFER,
                                     self._depth_rb)
        GL.glDrawBuffer(GL.GL_NONE)
        GL.glReadBuffer(GL.GL_NONE)
        if GL.glCheckFramebufferStatus(GL.GL_FRAMEBUFFER) != GL.GL_FRAMEBUFFER_COMPLETE:
            raise RendererUnavailable("this OpenGL cannot draw into a float depth buffer alone")
        self._opt = mujoco.MjvOption()
        self._opt.sitegroup[:] = 0  # sites are markers, not surfaces: rays pass through them
        self._cam = mujoco.MjvCamera()
        self._rect = mujoco.MjrRect(0, 0, K.width, K.height)
        self._buffer = np.empty(K.height * K.width, np.float32)
        self._rgb = np.empty((K.height, K.width, 3), np.uint8)
        # the geoms MuJoCo draws as static (on bodies welded to the world, not mocap): their depth
        # buffer is kept for the whole image and redrawn only when their key changes
        body = mj_model.geom_bodyid
        self._static = np.flatnonzero((mj_model.body_weldid[body] == 0) & (mj_model.body_mocapid[body] == -1))
        self._layer: tuple[bytes, np.ndarray] | None = None

    def _draw(self, mj_data: mujoco.MjData, T_world_camera: np.ndarray, geomgroup: np.ndarray | None,
              K: Intrinsics, colour: bool, categories: int = _ALL) -> np.ndarray:
        """Draw the scene's ``categories`` (``mjtCatBit`` flags) through ``K`` (the renderer's or
        a window's), each geom in its segmentation colour into MuJoCo's framebuffer, or
        (``colour`` False) into the float depth buffer alone (on llvmpipe, one core, the
        document's cell at 640 x 480: about 2.5 ms CPU, against 4.2 with colour); the array the
        depth is read into."""
        self._gl.make_current()
        if colour:
            mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._con)
        else:
            self._api.glBindFramebuffer(self._api.GL_FRAMEBUFFER, self._depth_fbo)
        self._opt.geomgroup[:] = 1 if geomgroup is None else np.asarray(geomgroup, dtype=np.uint8)
        scn, n = self._scene, self.near
        mujoco.mjv_updateScene(self.model, mj_data, self._opt, None, self._cam, categories, scn)
        T = np.asarray(T_world_camera, dtype=float)
        for cam in scn.camera:  # both eyes: the optical frame (z forward, y down) as OpenGL's camera
            cam.pos[:], cam.forward[:], cam.up[:] = T[:3, 3], T[:3, 2], -T[:3, 1]
            cam.orthographic = 0
            cam.frustum_near, cam.frustum_far = n, self.far
            # pixel u spans [u - 1/2, u + 1/2]: x / z = (u - cx) / fx there; rows run down the image
            cam.frustum_width = n * K.width / (2 * K.fx)
            cam.frustum_center = n * ((K.width - 1) / 2 - K.cx) / K.fx
            cam.frustum_top = n * (K.cy + 0.5) / K.fy
            cam.frustum_bottom = n * (K.cy + 0.5 - K.height) / K.fy
        self._rect.width, self._rect.height = K.width, K.height
        self._api.glColorMask(colour, colour, colour, colour)  # this context's own state
        mujoco.mjr_render(self._rect, scn, self._con)
        return self._buffer[:K.width * K.height].reshape(K.height, K.width)

    def depth(self, mj_data: mujoco.MjData, T_world_camera: np.ndarray,
              geomgroup: np.ndarray | None = None, window: Window | None = None) -> np.ndarray:
        """Depth along the optical axis [m], float32 (H, W), NaN where no geom is within ``far``;
        ``geomgroup`` (six 0/1 flags) limits the geoms drawn, as in ``mujoco.mj_multiRay``
        (default: every geom); ``window``: only that part of the image is drawn and returned.
        The whole image draws only the moving geoms over the static ones' kept depth
        (:meth:`_static_layer`); a window draws every geom."""
        if window is not None:
            buffer = self._depth_buffer(mj_data, T_world_camera, geomgroup, window.intrinsics(self.K), _ALL)
            return _depth_from_buffer(buffer, self.near, self.far)
        static = self._static_layer(mj_data, T_world_camera, geomgroup)
        dynamic = self._depth_buffer(mj_data, T_world_camera, geomgroup, self.K, _DYNAMIC)
        return _depth_from_layers(dynamic, static, self.near, self.far)

    def _depth_buffer(self, mj_data: mujoco.MjData, T_world_camera: np.ndarray,
                      geomgroup: np.ndarray | None, K: Intrinsics, categories: int) -> np.ndarray:
        """The reversed-z depth buffer (bottom row first) of ``categories`` drawn through ``K``."""
        buffer = self._draw(mj_data, T_world_camera, geomgroup, K, colour=False, categories=categories)
        GL = self._api
        GL.glBindFramebuffer(GL.GL_FRAMEBUFFER, self._depth_fbo)  # mjr_render ends on MuJoCo's
        GL.glReadPixels(0, 0, K.width, K.height, GL.GL_DEPTH_COMPONENT, GL.GL_FLOAT, buffer)
        return buffer

    def _static_layer(self, mj_data: mujoco.MjData, T_world_camera: np.ndarray,
                      geomgroup: np.ndarray | None) -> np.ndarray:
        """The depth buffer of the static geoms alone over the whole image, drawn again only when
        the camera pose, ``geomgroup`` or a static geom (its pose, size, colour, group) changed.
        A pixel's depth is its nearest fragment's, and each geom's fragments do not depend on the
        others drawn: the nearer of this layer and the moving geoms' buffer is, bit for bit, the
        depth of everything drawn at once (``tests/test_render.py``)."""
        m, g = self.model, self._static
        key = b"".join(np.ascontiguousarray(a).tobytes() for a in (
            np.asarray(T_world_camera, dtype=float), np.ones(6, np.uint8) if geomgroup is None else
            np.asarray(geomgroup, dtype=np.uint8), mj_data.geom_xpos[g], mj_data.geom_xmat[g], m.geom_size[g],
            m.geom_rgba[g], m.geom_group[g], m.geom_type[g], m.geom_dataid[g]))
        if self._layer is None or self._layer[0] != key:
            buffer = self._depth_buffer(mj_data, T_world_camera, geomgroup, self.K, _STATIC)
            self._layer = (key, buffer.copy())
        return self._layer[1]

    def depth_and_geoms(self, mj_data: mujoco.MjData, T_world_camera: np.ndarray,
                        geomgroup: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Depth as :meth:`depth` and the id of the geom each pixel shows (-1 for none), from one
        rendering."""
        buffer = self._draw(mj_data, T_world_camera, geomgroup, self.K, colour=True)
        mujoco.mjr_readPixels(self._rgb, buffer, self._rect, self._con)
        scn = self._scene
        lut = np.full(scn.ngeom + 1, -1, np.int32)  # colour k is the scene's geom with segid k - 1
        for g in scn.geoms[:scn.ngeom]:
            if g.segid >= 0 and g.objtype == mujoco.mjtObj.mjOBJ_GEOM:
                lut[g.segid + 1] = g.objid
        return _depth_from_buffer(buffer, self.near, self.far), _ids_from_colours(self._rgb, lut)

    def close(self) -> None:
        """Free the OpenGL resources (also freed when the renderer is collected), in this
        renderer's own context: MuJoCo frees its context's buffers by name in whichever context is
        current, which would blank another renderer's images."""
        gl, con = getattr(self, "_gl", None), getattr(self, "_con", None)
        if gl is None:
            return
        if con is not None:
            with gl.as_current():  # and back to the context current before
                self._api.glDeleteFramebuffers(1, [self._depth_fbo])
                self._api.glDeleteRenderbuffers(1, [self._depth_rb])
                con.free()
        gl.free()
        self._gl = None

    def __del__(self) -> None:
        if not sys.is_finalizing():  # at exit the process's contexts go with it
            self.close()


@njit(cache=True, parallel=True)
def _depth_from_buffer(buffer, near, far):  # pragma: no cover - compiled
    """Metric depth from a reversed-z depth buffer (bottom row first): b = n (f - z) / (z (f - n))."""
    h, w = buffer.shape
    out = np.empty((h, w), np.float32)
    for i in prange(h):
        for j in range(w):
            b = np.float64(buffer[h - 1 - i, j])
            out[i, j] = far * near / (b * (far - near) + near) if b > 0.0 else np.nan
    return out


@njit(cache=True, parallel=True)
def _depth_from_layers(dynamic, static, near, far):  # pragma: no cover - compiled
    """:func:`_depth_from_buffer` of the nearer of two reversed-z buffers (the larger value)."""
    h, w = dynamic.shape
    out = np.empty((h, w), np.float32)
    for i in prange(h):
        for j in range(w):
            b = np.float64(max(dynamic[h - 1 - i, j], static[h - 1 - i, j]))
            out[i, j] = far * near / (b * (far - near) + near) if b > 0.0 else np.nan
    return out


@njit(cache=True, parallel=True)
def _ids_from_colours(rgb, lut):  # pragma: no cover - compiled
    """Geom ids from segmentation colours (bottom row first; colour k: ``lut[k]``, k > ngeom: none)."""
    h, w = rgb.shape[:2]
    out = np.empty((h, w), np.int32)
    for i in prange(h):
        for j in range(w):
            k = np.int64(rgb[h - 1 - i, j, 0]) | np.int64(rgb[h - 1 - i, j, 1]) << 8 | np.int64(
                rgb[h - 1 - i, j, 2]) << 16
            out[i, j] = lut[k] if k < lut.shape[0] else -1
    return out


def incidence_angles(depth: np.ndarray, K: Intrinsics, scratch: np.ndarray | None = None) -> np.ndarray:
    """Angle [rad] between each pixel's ray and the surface normal there, float32 (H, W) (NaN where
    there is no depth). The normal is the cross product of the back-projected point's differences
    to its neighbours along the row and the column, each taken on the side with the smaller depth
    step, so a surface keeps its own normal up to its silhouette. ``scratch``: a float32
    (H + 2, W + 2) array for the padded image (default: one allocated here)."""
    depth = np.ascontiguousarray(depth, dtype=np.float32)
    h, w = depth.shape
    if scratch is None or scratch.shape != (h + 2, w + 2) or scratch.dtype != np.float32:
        scratch = np.empty((h + 2, w + 2), np.float32)
    return _incidence(depth, K.fx, K.fy, K.cx, K.cy, scratch)


#: arccos on [0, 1] as sqrt(1 - x) times this polynomial in x (Abramowitz & Stegun 4.4.46,
#: |error| <= 2e-8 rad, float32 rounding aside), a third of the cost of the library's arccos.
_ACOS = tuple(np.float32(a) for a in (1.5707963050, -0.2145988016, 0.0889789874, -0.0501743046,
                                        0.0308918810, -0.0170881256, 0.0066700901, -0.0012624911))


@njit(cache=True, inline="always")
def _acos01(x):  # pragma: no cover - compiled
    """arccos(x), x in [0, 1], float32."""
    a0, a1, a2, a3, a4, a5, a6, a7 = _ACOS
    return np.sqrt(np.float32(1.0) - x) * (a0 + x * (a1 + x * (a2 + x * (a3 + x * (a4 + x * (a5 + x * (
        a6 + x * a7)))))))


@njit(cache=True, inline="always")
def _nearer_step(z, before, after):  # pragma: no cover - compiled
    """(side, step): the neighbour (-1 before, +1 after, 0 none) whose depth differs less from z,
    and that difference (NaN depths never win); without branches, so that rows run as vectors."""
    db, da = before - z, after - z
    after_wins = (abs(da) < abs(db)) | (db != db)
    none = after_wins and da != da
    side = np.float32(0.0) if none else (np.float32(1.0) if after_wins else np.float32(-1.0))
    return side, (np.float32(0.0) if none else (da if after_wins else db))


@njit(cache=True, parallel=True, fastmath={"contract", "arcp", "afn"})
def _incidence(depth, fx, fy, cx, cy, pad):  # pragma: no cover - compiled
    """In float32 (within 1e-5 rad of float64; NaNs kept: no fast-math on them), on the image
    padded by a NaN border (no neighbour there), in ``pad`` (H + 2, W + 2)."""
    h, w = depth.shape
    f32 = np.float32
    nan, one = f32(np.nan), f32(1.0)
    ifx, ify = f32(1.0 / fx), f32(1.0 / fy)
    pad[0, :] = nan
    pad[-1, :] = nan
    pad[:, 0] = nan
    pad[:, -1] = nan
    pad[1:-1, 1:-1] = depth
    out = np.empty((h, w), np.float32)
    for i in prange(h):
        y = (f32(i) - f32(cy)) * ify
        for j in range(w):
            z = pad[i + 1, j + 1]
            x = (f32(j) - f32(cx)) * ifx
            su, du = _nearer_step(z, pad[i + 1, j], pad[i + 1, j + 2])
            sv, dv = _nearer_step(z, pad[i, j + 1], pad[i + 2, j + 1])
            # the back-projected differences to the row and the column neighbours
            ux, uy, uz = su * ifx * (z + du) + x * du, y * du, du
            vx, vy, vz = x * dv, sv * ify * (z + dv) + y * dv, dv
            nx, ny, nz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
            n2 = (nx * nx + ny * ny + nz * nz) * (x * x + y * y + one)
            cos = min(abs(nx * x + ny * y + nz) / np.sqrt(n2), one) if n2 > 0 else one
            out[i, j] = _acos01(cos) if z == z else nan
    return out
