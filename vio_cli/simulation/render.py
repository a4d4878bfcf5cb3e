"""Rendering the textured room seen by the simulated camera, and the exact ground truth of the images.

Each face of the room carries a texture deterministic from room.landmark_seed: procedural
(render.texture = procedural: multi-scale value noise plus random filled shapes of all sizes:
rich, non-repetitive, corner-rich) or photographic (scikit-image's bundled photographs, tiled,
mirrored, rotated and scaled over the face). A frame is rendered by casting one ray per pixel (the
pixel is undistorted once per camera, through the radial-tangential or the equidistant model),
intersecting the rays with the box (vectorised, `Room.intersect`) and sampling the texture atlas
bilinearly with cv2.remap.

The sensor (render.*, all off by default), in the order light reaches it: motion blur (the mean of
sub-frame renders along the true motion during the exposure; the image's timestamp is mid-exposure),
vignetting, the exposure's gain, shot and read noise, 8-bit quantisation. Each but the blur is a pure
function of the image (vignetting_factor/apply_vignetting, exposure_gain, add_sensor_noise, quantize).

An equidistant (fisheye) image can reach past 90 deg off the optical axis; such rays have no
undistorted pinhole pixel (the contract of tracks.csv and of these helpers), so those pixels are
rendered black, like the outside of a fisheye's image circle (Renderer.valid).

Ground truth for front-end tests:
    backproject_to_walls(scene, T_WC, pixels)    pixels of a rendered frame -> 3-D points on the room
    project_points(scene, T_WC, points_W)        3-D points -> pixels of a rendered frame (and depths)
`scene` is a SimulatedDataset or a Scene; T_WC is the camera pose (4x4, camera to world), e.g.
``ds.camera_pose(frame_index)``. Pixels are distorted (as in the PNGs) unless distorted=False.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import cv2
import numpy as np

from vio_cli.io.atomic import atomic_output
from vio_cli.simulation.config import RenderConfig
from vio_cli.simulation.scene import MountedCamera, Room

MAX_ATLAS_ROWS = 32000  # cv2.remap addresses the source with 16-bit coordinates


@dataclass(frozen=True)
class Scene:
    """What rendering needs: the room, the camera, the texture and sensor parameters, and the seed
    of the sensor's noise and exposure changes (the dataset's --seed)."""

    room: Room
    camera: MountedCamera
    texture_seed: int
    render: RenderConfig
    seed: int = 0

    @property
    def texel_size(self) -> float:
        return self.render.texel_size

    @classmethod
    def of(cls, obj) -> "Scene":
        if isinstance(obj, Scene):
            return obj
        cfg = obj.config  # a SimulatedDataset
        return cls(room=obj.room, camera=obj.camera, texture_seed=cfg.room.landmark_seed, render=cfg.render,
                   seed=obj.seed)


def _split_pose(T_WC: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    T_WC = np.asarray(T_WC, dtype=float)
    return T_WC[:3, :3], T_WC[:3, 3]


def project_points(scene, T_WC: np.ndarray, points_W: np.ndarray, distorted: bool = True
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Exact pixels (N,2) and depths (N,) of world points in the frame with camera pose T_WC."""
    s = Scene.of(scene)
    R_WC, p_WC = _split_pose(T_WC)
    X_C = s.camera.world_to_camera(R_WC, p_WC, np.atleast_2d(np.asarray(points_W, dtype=float)))
    return s.camera.model.project(X_C, distorted=distorted)


def backproject_to_walls(scene, T_WC: np.ndarray, pixels: np.ndarray, distorted: bool = True) -> np.ndarray:
    """The world points (N,3) on the room's surfaces (walls, floor, ceiling) seen at `pixels` (N,2)."""
    s = Scene.of(scene)
    R_WC, p_WC = _split_pose(T_WC)
    xy = s.camera.model.pixels_to_normalized(np.atleast_2d(np.asarray(pixels, dtype=float)))
    if distorted:
        xy = s.camera.model.undistort_normalized(xy)
    rays = np.concatenate([xy, np.ones(xy.shape[:-1] + (1,))], axis=-1) @ R_WC.T
    points, _, _ = s.room.intersect(p_WC, rays)
    return points


# --------------------------------------------------------------------------------------------- texture

NOISE_CELLS = (1.0, 0.5, 0.25, 0.12, 0.06, 0.04)  # m, octaves of the background noise


def _value_noise(rng: np.random.Generator, rows: int, cols: int, texel: float, finest: float) -> np.ndarray:
    """Sum of octaves of smooth (bicubic-interpolated) random grids, cell sizes 1 m down to `finest`
    (every octave draws its random numbers, so the coarse ones do not depend on `finest`)."""
    out = np.zeros((rows, cols), dtype=np.float32)
    for cell in NOISE_CELLS:
        n = max(cell / texel, 1.0)
        grid = rng.standard_normal((int(rows / n) + 4, int(cols / n) + 4)).astype(np.float32)
        up = cv2.resize(grid, (int(round(grid.shape[1] * n)), int(round(grid.shape[0] * n))),
                        interpolation=cv2.INTER_CUBIC)
        if cell >= finest - 1e-12:
            out += (cell ** 0.4) * up[:rows, :cols]
    out *= 1.0 / (out.std() + 1e-12)
    return out


def face_texture(seed: int, face: int, rows: int, cols: int, cfg) -> np.ndarray:
    """float32 texture of one face (0..255): multi-scale noise background and random filled shapes
    (discs, triangles, quadrilaterals) of 3-40 cm; `cfg` is a RenderConfig."""
    texel = cfg.texel_size
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x7E47, face]))
    noise = _value_noise(rng, rows, cols, texel, cfg.finest_noise_scale)
    img = np.clip(128.0 + cfg.noise_amplitude * noise, 0, 255).astype(np.uint8)
    area = rows * cols * texel * texel
    for _ in range(int(round(cfg.shapes_per_m2 * area))):
        radius = np.exp(rng.uniform(np.log(0.03), np.log(0.4))) / texel
        cx, cy = rng.uniform(0, cols), rng.uniform(0, rows)
        gray = int(rng.integers(0, 256))
        kind = rng.integers(0, 3)
        if kind == 0:
            cv2.circle(img, (int(cx * 16), int(cy * 16)), int(radius * 16), gray, -1, cv2.LINE_AA, 4)
        else:  # a random triangle or quadrilateral
            k = 3 if kind == 1 else 4
            ang = np.sort(rng.uniform(0, 2 * np.pi, k))
            rad = radius * rng.uniform(0.5, 1.0, k)
            pts = np.stack([cx + rad * np.cos(ang), cy + rad * np.sin(ang)], axis=-1)
            cv2.fillPoly(img, [np.round(pts * 16).astype(np.int32)], gray, cv2.LINE_AA, 4)
    tex = cv2.GaussianBlur(img.astype(np.float32), (0, 0), 0.7)
    return np.clip(128.0 + cfg.texture_contrast * (tex - 128.0), 0.0, 255.0).astype(np.float32)


# scikit-image's photographs bundled in its wheel (skimage.data loads them without a network):
# natural scenes, materials and objects; graphics, mostly-black and synthetic images are left out
PHOTOS = ("brick", "grass", "gravel", "camera", "astronaut", "coffee", "chelsea", "rocket", "coins", "moon",
          "page", "immunohistochemistry", "cell", "clock")


@functools.lru_cache(maxsize=1)
def photo_library() -> tuple[np.ndarray, ...]:
    """The photographs of PHOTOS in grey (float32, 0..255)."""
    from skimage import data

    photos = []
    for name in PHOTOS:
        img = np.asarray(getattr(data, name)())
        if img.ndim == 3:
            img = cv2.cvtColor(np.ascontiguousarray(img[..., :3]), cv2.COLOR_RGB2GRAY)
        photos.append(img.astype(np.float32))
    return tuple(photos)


def photographic_face_texture(seed: int, face: int, rows: int, cols: int, cfg) -> np.ndarray:
    """float32 texture of one face (0..255): square tiles of render.photo_tile_size, each a random
    photograph of photo_library(), randomly mirrored and turned by a multiple of 90 deg, scaled so its
    short side covers 1 to 1.5 tiles (INTER_AREA when shrinking: no aliasing) and cropped at random."""
    tile = max(int(round(cfg.photo_tile_size / cfg.texel_size)), 8)
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x9407, face]))
    photos = photo_library()
    out = np.empty((rows, cols), dtype=np.float32)
    for r0 in range(0, rows, tile):
        for c0 in range(0, cols, tile):
            img = photos[int(rng.integers(len(photos)))]
            if rng.random() < 0.5:
                img = img[:, ::-1]
            img = np.rot90(img, int(rng.integers(4)))
            scale = tile * rng.uniform(1.0, 1.5) / min(img.shape)
            size = (max(int(np.ceil(img.shape[1] * scale)), tile), max(int(np.ceil(img.shape[0] * scale)), tile))
            img = cv2.resize(np.ascontiguousarray(img), size,
                             interpolation=cv2.INTER_AREA if scale < 1 else cv2.INTER_CUBIC)
            i, j = int(rng.integers(img.shape[0] - tile + 1)), int(rng.integers(img.shape[1] - tile + 1))
            h, w = min(tile, rows - r0), min(tile, cols - c0)
            out[r0:r0 + h, c0:c0 + w] = img[i:i + h, j:j + w]
    return np.clip(128.0 + cfg.texture_contrast * (out - 128.0), 0.0, 255.0).astype(np.float32)


@dataclass(frozen=True)
class TextureAtlas:
    image: np.ndarray  # float32 (rows, cols), faces stacked vertically
    row_offset: np.ndarray  # (6,)
    rows: np.ndarray  # (6,)
    cols: np.ndarray  # (6,)


def build_atlas(scene: Scene) -> TextureAtlas:
    sizes = []
    for face in range(6):
        ea, eb = scene.room.face_extent(face)
        sizes.append((int(np.ceil(eb / scene.texel_size)) + 1, int(np.ceil(ea / scene.texel_size)) + 1))
    rows = np.array([r for r, _ in sizes])
    cols = np.array([c for _, c in sizes])
    pad = 4
    offsets = np.concatenate([[0], np.cumsum(rows + pad)[:-1]])
    total = int(offsets[-1] + rows[-1])
    if total > MAX_ATLAS_ROWS:
        raise ValueError("render.texel_size", f"= {scene.texel_size} gives a {total}-row texture atlas for this "
                                              f"room (max {MAX_ATLAS_ROWS}); use a larger texel")
    atlas = np.full((total, int(cols.max())), 128.0, dtype=np.float32)
    texture = photographic_face_texture if scene.render.texture == "photographic" else face_texture
    for face, (r, c) in enumerate(sizes):
        atlas[offsets[face]:offsets[face] + r, :c] = texture(scene.texture_seed, face, r, c, scene.render)
    return TextureAtlas(image=atlas, row_offset=offsets, rows=rows, cols=cols)


# ---------------------------------------------------------------------------------------------- sensor

def exposure_times_ns(t_ns: int, exposure_s: float, samples: int) -> np.ndarray:
    """The sub-frame times of a motion-blurred image stamped t_ns: `samples` times spread evenly over
    the exposure, centred on t_ns (the timestamp is mid-exposure); just t_ns without an exposure."""
    if exposure_s <= 0 or samples <= 1:
        return np.array([t_ns], dtype=np.int64)
    u = (np.arange(samples) + 0.5) / samples - 0.5
    return t_ns + np.round(u * exposure_s * 1e9).astype(np.int64)


def vignetting_factor(rays_C: np.ndarray, strength: float) -> np.ndarray:
    """Relative illumination 1 - s + s cos^4(theta) of rays (..., 3) theta off the optical axis: the
    natural cos^4 falloff of a lens, mixed with no falloff by the strength s (0: none, 1: cos^4)."""
    rays_C = np.asarray(rays_C, dtype=np.float64)
    cos_theta = rays_C[..., 2] / np.linalg.norm(rays_C, axis=-1)
    return (1.0 - strength + strength * cos_theta ** 4).astype(np.float32)


def apply_vignetting(image: np.ndarray, factor: np.ndarray) -> np.ndarray:
    return (np.asarray(image, dtype=np.float32) * factor).astype(np.float32)


def exposure_gain(t_s, amplitude: float, period_s: float, phase: float = 0.0):
    """The exposure's gain at time t_s: exp(a sin(2 pi t / period + phase)), smooth in time, between
    exp(-a) and exp(a) (brightness changes as an auto-exposure makes them)."""
    return np.exp(amplitude * np.sin(2.0 * np.pi * np.asarray(t_s, dtype=float) / period_s + phase))


def add_sensor_noise(image: np.ndarray, shot_sigma: float, read_sigma: float, rng: np.random.Generator
                     ) -> np.ndarray:
    """The image (grey levels) with shot and read noise.

    Shot noise: the pixel collects n ~ Poisson(I / g) electrons and reads g n grey levels, where the
    conversion gain g = shot_sigma^2 / 128 makes the std shot_sigma at mid-grey (sqrt(g I) in general).
    Read noise: Gaussian, std read_sigma grey levels.
    """
    out = np.asarray(image, dtype=np.float64)
    if shot_sigma > 0:
        g = shot_sigma ** 2 / 128.0
        out = g * rng.poisson(np.maximum(out, 0.0) / g)
    if read_sigma > 0:
        out = out + read_sigma * rng.standard_normal(out.shape)
    return out.astype(np.float32)


def quantize(image: np.ndarray) -> np.ndarray:
    """8-bit grey levels: rounded, saturated at 0 and 255."""
    return np.clip(np.rint(image), 0, 255).astype(np.uint8)


class Renderer:
    """Renders grayscale frames of a scene; the per-pixel rays and the atlas are computed once."""

    def __init__(self, scene):
        self.scene = Scene.of(scene)
        cam = self.scene.camera.model
        self.atlas = build_atlas(self.scene)
        u, v = np.meshgrid(np.arange(cam.width, dtype=float), np.arange(cam.height, dtype=float))
        xy_d = cam.pixels_to_normalized(np.stack([u.ravel(), v.ravel()], axis=-1))
        xy = cam.undistort_normalized(xy_d)
        shape = (cam.height, cam.width)
        # pixels with a ray (all but those of an equidistant image past 90 deg off the axis, whose
        # undistortion does not invert: the lens model maps the found point elsewhere)
        self.valid = np.ones(shape, dtype=bool)
        if cam.distortion_model == "equidistant":
            with np.errstate(invalid="ignore", over="ignore"):
                ok = np.all(np.isfinite(xy), axis=1)
                ok[ok] &= np.linalg.norm(cam.distort_normalized(xy[ok]) - xy_d[ok], axis=1) < 1e-6
            xy[~ok] = 0.0
            self.valid = ok.reshape(shape)
        self._all_valid = bool(self.valid.all())
        self.rays_C = np.concatenate([xy, np.ones((len(xy), 1))], axis=-1)
        self.rays_C32 = self.rays_C.astype(np.float32)
        self._max_col = (self.atlas.cols - 1).astype(np.float32)
        self._max_row = (self.atlas.rows - 1).astype(np.float32)
        self._row_offset = self.atlas.row_offset.astype(np.float32)
        r = self.scene.render
        self.vignetting = vignetting_factor(self.rays_C, r.vignetting).reshape(shape) if r.vignetting > 0 else None
        self.gain_phase = float(np.random.default_rng(np.random.SeedSequence([self.scene.seed, 0x6A1]))
                                .uniform(0.0, 2.0 * np.pi))

    def texture_coordinates(self, T_WC: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Atlas column and row (float32, image shaped) seen by every pixel.

        The ray-box exit of `Room.intersect`, unrolled per axis in float32 for speed: along axis i the
        ray reaches its bound at t_i = (bound_i - o_i) / d_i; it leaves through the nearest one.
        """
        R_WC, p_WC = _split_pose(T_WC)
        room, texel = self.scene.room, self.scene.texel_size
        # d_W = R_WC d_C written out elementwise (no BLAS kernel, so the bits do not depend on the CPU's one)
        R = R_WC.astype(np.float32)
        x, y = self.rays_C32[:, 0], self.rays_C32[:, 1]
        d = np.empty_like(self.rays_C32)
        for i in range(3):
            d[:, i] = R[i, 0] * x + R[i, 1] * y + R[i, 2]
        o = p_WC.astype(np.float32)
        t_axis = []
        with np.errstate(divide="ignore", invalid="ignore"):
            for i in range(3):
                di = d[:, i]
                bound = np.where(di > 0, np.float32(room.hi[i]), np.float32(room.lo[i]))
                ti = (bound - o[i]) / di
                ti[~np.isfinite(ti) | (ti < 0)] = np.inf
                t_axis.append(ti)
        t = np.minimum(np.minimum(t_axis[0], t_axis[1]), t_axis[2])
        axis = np.where(t == t_axis[0], 0, np.where(t == t_axis[1], 1, 2))
        face = 2 * axis + (np.take_along_axis(d, axis[:, None], axis=1)[:, 0] > 0)
        hit = [o[i] + t * d[:, i] for i in range(3)]
        # in-plane coordinates of each face (Room.FACES): x-walls (y, z), y-walls (x, z), floor/ceiling (x, y)
        coord_a = np.where(axis == 0, hit[1] - np.float32(room.lo[1]), hit[0] - np.float32(room.lo[0]))
        coord_b = np.where(axis == 2, hit[1] - np.float32(room.lo[1]), hit[2] - np.float32(room.lo[2]))
        # texel (i, j) has its centre at ((j + 0.5) texel, (i + 0.5) texel) in the face's coordinates
        inv = np.float32(1.0 / texel)
        col = np.clip(coord_a * inv - np.float32(0.5), 0.0, self._max_col[face])
        row = np.clip(coord_b * inv - np.float32(0.5), 0.0, self._max_row[face]) + self._row_offset[face]
        shape = (self.scene.camera.model.height, self.scene.camera.model.width)
        return col.reshape(shape), row.reshape(shape)

    def radiance(self, T_WC: np.ndarray) -> np.ndarray:
        """float32 (height, width): the texture seen with camera pose T_WC, before the sensor."""
        map_x, map_y = self.texture_coordinates(T_WC)
        img = cv2.remap(self.atlas.image, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        if not self._all_valid:
            img[~self.valid] = 0.0
        return img

    def render(self, T_WC: np.ndarray) -> np.ndarray:
        """uint8 (height, width) image of the frame with camera pose T_WC, no sensor effects."""
        return quantize(self.radiance(T_WC))

    def expose(self, T_WC_exposure: np.ndarray, t_s: float, frame: int) -> np.ndarray:
        """uint8 image of frame number `frame` (the noise's stream), t_s seconds into the sequence (the
        gain), whose camera went through the poses T_WC_exposure (K,4,4) during the exposure: the mean
        of their renders (motion blur), then vignetting, gain, noise and quantisation as configured."""
        r = self.scene.render
        img = self.radiance(T_WC_exposure[0])
        if len(T_WC_exposure) > 1:
            for T in T_WC_exposure[1:]:
                img += self.radiance(T)
            img *= np.float32(1.0 / len(T_WC_exposure))
        if self.vignetting is not None:
            img = apply_vignetting(img, self.vignetting)
        if r.gain_amplitude > 0:
            img = img * np.float32(exposure_gain(t_s, r.gain_amplitude, r.gain_period_s, self.gain_phase))
        if r.noise_shot_sigma > 0 or r.noise_read_sigma > 0:
            rng = np.random.default_rng(np.random.SeedSequence([self.scene.seed, 0x5E50, frame]))
            img = add_sensor_noise(img, r.noise_shot_sigma, r.noise_read_sigma, rng)
        return quantize(img)


def exposure_poses(ds, frame: int) -> np.ndarray:
    """T_WC (K,4,4) of camera frame `frame` of a SimulatedDataset during its exposure
    (render.blur_exposure_s, render.blur_samples sub-frames centred on the frame's true time)."""
    r = ds.config.render
    if r.blur_exposure_s <= 0 or r.blur_samples <= 1:
        return ds.camera_pose(frame)[None]
    return ds.camera_poses_at(exposure_times_ns(int(ds.frame_t_ns[frame]), r.blur_exposure_s, r.blur_samples))


def render_frame(ds, frame: int, renderer: Renderer | None = None) -> np.ndarray:
    """The rendered image of camera frame `frame` of a SimulatedDataset (what cam0/data/ holds, with the
    sensor effects of its config); pass a Renderer(ds) when rendering several frames (building the
    texture atlas takes a while)."""
    renderer = renderer or Renderer(ds)
    t_s = (int(ds.frame_t_ns[frame]) - int(ds.frame_t_ns[0])) * 1e-9
    return renderer.expose(exposure_poses(ds, frame), t_s, frame)


def write_rendered_frames(ds, folder: Path, names: list[str], progress: Callable[[str, int, int], None] | None = None,
                          ) -> None:
    renderer = Renderer(ds)
    params = [cv2.IMWRITE_PNG_COMPRESSION, int(ds.config.render.png_compression)]
    folder.mkdir(parents=True, exist_ok=True)
    total = len(names)
    if progress:
        progress("render", 0, total)
    for i, name in enumerate(names):
        ok, buf = cv2.imencode(".png", render_frame(ds, i, renderer), params)
        if not ok:
            raise RuntimeError(f"PNG encoding failed for frame {i}")
        with atomic_output(folder / name) as tmp:
            tmp.write_bytes(buf.tobytes())
        if progress and (i % 10 == 9 or i == total - 1):
            progress("render", i + 1, total)
