"""The agent's camera drawn with OpenGL (moderngl on a headless EGL context).

On a machine without a GPU, EGL gives Mesa's llvmpipe (software, multi-threaded); with a GPU
and its EGL driver, the GPU. One draw call renders RGB, metric depth and the instance mask
into three colour attachments, read back as numpy arrays. pybullet keeps collisions and ray
casts; this module only draws.

Same image as TinyRenderer, by construction:
- the triangles of `gl_meshes.py` (pybullet's own tessellation of boxes, cylinders, spheres);
- TinyRenderer's shading (TinyRenderer.cpp, `Shader::fragment`, shadows off): base colour
  c = texel x tint in 0..255, truncated; colour = int(ambient c + (diffuse max(0, n.l)
  + specular max(r_z, 0)^2) c light), capped at 255, with n and l in the world frame;
- the same texture images (textures.py), sampled at the nearest texel with wrapping, rows
  flipped as pybullet flips them on load;
- the same pixel centres: the projection is shifted by half a pixel so that pixel (u, v)
  looks along ((u - cx) / fx, (v - cy) / fy) with the intrinsics of `CameraConfig`
  (cx = W/2, cy = H/2 - 1), TinyRenderer's convention. Intrinsics mean the same with both.
- depth is 1 / gl_FragCoord.w, the camera-frame z of the surface (exact, no buffer
  linearisation), inf where nothing is drawn; mask holds pybullet body ids, -1 background.

A mesh home (every part a mesh) is drawn from an index buffer over welded vertices, each
triangle's normal read by gl_PrimitiveID (`gl_indexed.py`: the same numbers, the same pixels),
in 0.5 m cubes culled by the frustum, and kept in the disk cache; other scenes from the flat list
over its welded corners (`welded_corners`: an index buffer, the same pixels), kept in the disk
cache too (`_welded_flat_list`).

One EGL context serves every renderer of a process (contexts are costly: threads and memory
in llvmpipe); each render makes it current under a lock, so renders from several threads
(the console's) are serialised and safe.
"""

from __future__ import annotations

import os
import threading
from dataclasses import dataclass
from typing import TYPE_CHECKING, Sequence

import numpy as np

from vlmnav_app.scenes.parts import Part

from .camera import CameraConfig
from .gl_indexed import (FACE_TEXTURE_WIDTH, IndexedMesh, _groups, entry_name, face_arrays, face_texture,
                         flat_entry_name, read_entry_mesh, read_flat_entry, save_entry, save_flat_entry, weld)
from .gl_meshes import SceneMesh, scene_mesh
from .textures import part_texture_key, texture_pixels

if TYPE_CHECKING:  # moderngl is imported where it is used: a machine without it falls back
    import moderngl

TextureKey = tuple[str, tuple[int, int, int]]  # part_texture_key's (pattern, colour)

# Where libEGL / libGL are looked up; the override exists so a test (or a user) can point at
# a library that is not there and see the fallback for real.
EGL_LIBRARY_ENV = "VLMNAV_EGL_LIBRARY"
EGL_LIBRARY = "libEGL.so.1"
GL_LIBRARY = "libGL.so.1"
BACKGROUND_RGB = (255, 255, 255)  # TinyRenderer's clear colour (measured)
# Coplanar faces tie in depth: two walls meeting at a T (one's end face lies in the other's
# side face), a sink's basin disc in the top of its bowl. The 24-bit depth buffer then picks
# pixel by pixel, in stripes. TinyRenderer draws bodies, and each body's links, in order and
# lets the later one win a tie (its depth test is `>=`); pulling each part forward by a few
# depth steps per body and per link does the same here. At 5 m, 60 bodies apart is under
# 1 cm of depth ordering; the depth values read back are unchanged.
DEPTH_STEP_NDC = 2.0 / 2**24  # one step of the 24-bit depth buffer, in NDC
TIE_STEPS_PER_BODY = 4
TIE_STEPS_PER_LINK = 2

_VERTEX_SHADER = """
#version 330
uniform mat4 world_to_clip;
uniform float depth_step;  // NDC per tie rank: see TIE_STEPS_PER_BODY
in vec3 in_position;
in vec3 in_normal;
in vec2 in_uv;
in vec3 in_colour;
in ivec3 in_ids;
out vec3 v_normal;
out vec2 v_uv;
out vec3 v_colour;
flat out int v_body;
flat out int v_layer;
void main() {
    gl_Position = world_to_clip * vec4(in_position, 1.0);
    gl_Position.z -= depth_step * float(in_ids.z) * gl_Position.w;
    v_normal = in_normal;
    v_uv = in_uv;
    v_colour = in_colour;
    v_body = in_ids.x;
    v_layer = in_ids.y;
}
"""

_FRAGMENT_SHADER = """
#version 330
uniform sampler2DArray textures;
uniform vec3 light_dir;      // unit vector towards the light, world frame
uniform vec3 light_colour;
uniform vec3 coefficients;   // ambient, diffuse, specular
in vec3 v_normal;
in vec2 v_uv;
in vec3 v_colour;
flat in int v_body;
flat in int v_layer;
layout(location = 0) out vec4 out_colour;
layout(location = 1) out float out_depth;
layout(location = 2) out int out_body;
void main() {
    vec3 texel = vec3(255.0);
    if (v_layer >= 0) {
        texel = floor(texture(textures, vec3(v_uv, float(v_layer))).rgb * 255.0 + 0.5);
    }
    vec3 base = floor(texel * v_colour + 1e-3);  // TinyRenderer keeps colours as bytes
    vec3 n = normalize(v_normal);
    if (!gl_FrontFacing) n = -n;  // a mesh home's surfaces are two-sided (culling is off there)
    float nl = dot(n, light_dir);
    float diffuse = max(0.0, nl);
    vec3 reflected = normalize(n * (2.0 * nl) - light_dir);
    float specular = pow(max(reflected.z, 0.0), 2.0);  // TinyRenderer's exponent without a map
    vec3 lit = coefficients.x * base
        + (coefficients.y * diffuse + coefficients.z * specular) * base * light_colour;
    out_colour = vec4(min(floor(lit), vec3(255.0)) / 255.0, 1.0);
    out_depth = 1.0 / gl_FragCoord.w;
    out_body = v_body + 1;  // 0 = background: integer attachments clear to 0
}
"""


def _indexed_shaders() -> tuple[str, str]:
    """The same shaders for `gl_indexed.py`'s meshes: the normal is the triangle's, read by
    gl_PrimitiveID (first_face: the draw call's first triangle), not a vertex attribute."""
    vertex = _VERTEX_SHADER
    for line in ("in vec3 in_normal;\n", "out vec3 v_normal;\n", "    v_normal = in_normal;\n"):
        assert line in vertex
        vertex = vertex.replace(line, "")
    fragment = _FRAGMENT_SHADER
    for old, new in (("in vec3 v_normal;\n", "uniform sampler2D face_normals;\nuniform int first_face;\n"),
                     ("vec3 n = normalize(v_normal);",
                      "int face = first_face + gl_PrimitiveID;\n"
                      f"    vec3 n = normalize(texelFetch(face_normals, ivec2(face % {FACE_TEXTURE_WIDTH}, "
                      f"face / {FACE_TEXTURE_WIDTH}), 0).rgb);")):
        assert old in fragment
        fragment = fragment.replace(old, new)
    return vertex, fragment


class GLUnavailable(RuntimeError):
    """No OpenGL 3.3 context could be made through EGL (no libEGL, no driver, ...)."""


@dataclass
class _Target:
    """Framebuffers of one resolution: `framebuffer` draws into all attachments; each clear
    framebuffer holds one of them, because a clear value goes to every attachment of a
    framebuffer as raw bits (1.0 would land in the integer mask as 1065353216)."""

    framebuffer: moderngl.Framebuffer
    # (framebuffer, clear colour); the first holds the depth buffer too
    clears: tuple[tuple[moderngl.Framebuffer, tuple[float, float, float, float]], ...]

    def release(self) -> None:
        for attachment in (*self.framebuffer.color_attachments, self.framebuffer.depth_attachment):
            attachment.release()
        for framebuffer, _ in self.clears:
            framebuffer.release()
        self.framebuffer.release()


class _SharedContext:
    _lock = threading.RLock()
    _context = None
    _error: str | None = None

    @classmethod
    def get(cls):
        with cls._lock:
            if cls._context is None and cls._error is None:
                try:
                    cls._context = _create_context()
                except GLUnavailable as error:
                    cls._error = str(error)
            if cls._context is None:
                raise GLUnavailable(cls._error)
            return cls._context


def gl_context_made() -> bool:
    """Whether this process has made its GL context (a process that has cannot fork a worker
    safely: the EGL display and llvmpipe's threads do not survive a fork)."""
    return _SharedContext._context is not None


def _create_context():
    try:
        import moderngl
    except ImportError as error:
        raise GLUnavailable(f"moderngl is not installed ({error})") from None
    libegl = os.environ.get(EGL_LIBRARY_ENV, EGL_LIBRARY)
    try:
        ctx = moderngl.create_context(standalone=True, backend="egl", require=330, libegl=libegl, libgl=GL_LIBRARY)
    except Exception as error:  # glcontext raises plain Exceptions with the EGL call that failed
        raise GLUnavailable(f"no EGL context ({_first_line(error)})") from None
    try:
        _probe(ctx)
    except Exception as error:  # a driver that cannot compile or draw what we need
        ctx.release()
        raise GLUnavailable(f"the EGL context cannot run the renderer ({_first_line(error)})") from None
    return ctx


# Mesa's llvmpipe draws with a thread per core (LP_NUM_THREADS, read when the context is made);
# GPU drivers ignore it.
LLVMPIPE_THREADS_ENV = "LP_NUM_THREADS"


def draw_in_calling_thread() -> None:
    """Have llvmpipe draw in the thread that asks (unless the user chose LP_NUM_THREADS): for a
    process that is one of as many eval workers as there are cores, where the other workers are
    the parallelism. Its draw threads would only hand the same cores to and fro (measured on 2
    cores: 8.4 ms of CPU a 512x288 frame in two threads, 6.7 ms in the calling one). Call it
    before this process's first context."""
    os.environ.setdefault(LLVMPIPE_THREADS_ENV, "0")


def _probe(ctx) -> None:
    """Compile the shaders and draw into the three attachments once, so a context that cannot
    is refused here (and the world falls back) rather than failing in the middle of a scene."""
    with ctx:
        program = ctx.program(vertex_shader=_VERTEX_SHADER, fragment_shader=_FRAGMENT_SHADER)
        size = (4, 4)
        attachments = [ctx.renderbuffer(size, 3), ctx.renderbuffer(size, 1, dtype="f4"), ctx.renderbuffer(size, 1, dtype="i4")]
        framebuffer = ctx.framebuffer(attachments, ctx.depth_renderbuffer(size))
        framebuffer.use()
        framebuffer.read(components=1, attachment=2, dtype="i4")
        for thing in (framebuffer, framebuffer.depth_attachment, *attachments, program):
            thing.release()


def _first_line(error: Exception) -> str:
    text = str(error).strip()
    return text.splitlines()[0] if text else type(error).__name__


def context_lock() -> threading.RLock:
    return _SharedContext._lock


def shared_context():
    """The process's EGL context (made on first use); GLUnavailable says why there is none."""
    return _SharedContext.get()


class GLRenderer:
    """The scene's parts on the GPU (or llvmpipe); `render` returns (rgb, depth, mask)."""

    def __init__(self, parts: Sequence[Part], body_of_owner: dict[str, int], lighting, textures: bool = True,
                 indexed: bool = True, welded: bool = True):
        """`indexed`: draw a mesh home (every part a mesh) from an index buffer (the same pixels;
        False: the flat triangle list, for comparison). `welded`: draw a box-built scene's flat
        list from an index buffer over its equal corners (`welded_corners`: the same pixels;
        False: every corner, for comparison)."""
        self.ctx = _SharedContext.get()
        self._targets: dict[tuple[int, int], _Target] = {}
        # Scans and artists' meshes are not reliably wound: draw both sides of a mesh home.
        self.cull = not any(part.shape == "mesh" for part in parts)
        with context_lock(), self.ctx:
            layers = _texture_layers(parts) if textures else {}
            images = _mesh_images(parts, first=len(layers)) if textures else {}
            image_layer = lambda image: images.get(id(image), (None, -1))[1]  # noqa: E731
            # a mesh home's own triangles: indexed over welded vertices (gl_indexed.py)
            self.indexed = indexed and bool(parts) and all(part.shape == "mesh" for part in parts)
            self._face_normals: moderngl.Texture | None = None
            mesh: IndexedMesh | SceneMesh | tuple[np.ndarray, np.ndarray, np.ndarray]
            self._chunks: Chunks | None = None
            layer_of = lambda part: _part_layer(layers, part)  # noqa: E731
            if self.indexed:
                mesh, self._chunks = _indexed_mesh(parts, body_of_owner, image_layer)
                self._program = self.ctx.program(*_indexed_shaders())
            elif self.cull and welded:  # a box-built scene: its welded flat list, maybe from the disk cache
                mesh = _welded_flat_list(parts, body_of_owner, layer_of)
                self._program = self.ctx.program(vertex_shader=_VERTEX_SHADER, fragment_shader=_FRAGMENT_SHADER)
            else:
                flat = scene_mesh(parts, body_of_owner, layer_of, tie_rank, image_layer=image_layer)
                mesh, self._chunks = (chunked(flat) if not self.cull else (flat, None))
                self._program = self.ctx.program(vertex_shader=_VERTEX_SHADER, fragment_shader=_FRAGMENT_SHADER)
            self._textures = self._upload_textures(layers, [image for image, _ in images.values()])
            if isinstance(mesh, IndexedMesh):  # self.indexed
                self.triangles = mesh.triangles
                self._buffers, self._vao = self._upload_indexed(mesh)
            elif isinstance(mesh, tuple):  # welded corners and their index buffer
                self.triangles = len(mesh[2]) // 3
                self._buffers, self._vao = self._upload_corners(*mesh)
            else:  # every corner: a mesh home's chunks are drawn by corner ranges (or welded=False)
                self.triangles = mesh.triangles
                self._buffers, self._vao = self._upload_corners(mesh.floats, mesh.ints, None)
            self._set_lighting(lighting)

    # ------------------------------------------------------------------ setup
    def _upload_textures(self, layers: dict[TextureKey, int], mesh_images: Sequence[np.ndarray] = ()):
        ctx = self.ctx
        images = [texture_pixels(*key) for key in sorted(layers, key=layers.__getitem__)]
        if mesh_images:  # a mesh home's own textures: one square layer size for all
            images = [_resampled(im, _layer_side(images, mesh_images)) for im in [*images, *mesh_images]]
        if not images:
            images = [np.full((1, 1, 3), 255, np.uint8)]  # a sampler needs some texture
        size = images[0].shape[0]
        # RGBA layers written in place (a stack of dstacks copied each layer three times: 17 ms of
        # a bundled apartment's build); pybullet flips a texture's rows on load
        # (Model::setDiffuseTextureFromData)
        data = np.empty((len(images), size, size, 4), np.uint8)
        data[..., 3] = 255
        for layer, image in zip(data, images):
            layer[..., :3] = image[::-1]
        texture = ctx.texture_array((size, size, len(images)), 4, data)
        import moderngl

        texture.filter = (moderngl.NEAREST, moderngl.NEAREST)  # TinyRenderer: nearest texel
        texture.repeat_x = texture.repeat_y = True
        texture.use(location=0)
        self._program["textures"].value = 0
        return texture

    def _upload_corners(self, corner_floats: np.ndarray, corner_ints: np.ndarray, index: np.ndarray | None):
        if index is not None and not len(index):
            index = None  # nothing to draw: no index buffer (an empty one cannot be made)
        floats = self.ctx.buffer(np.ascontiguousarray(corner_floats).tobytes() or b"\0" * 44)
        ints = self.ctx.buffer(np.ascontiguousarray(corner_ints).tobytes() or b"\0" * 12)
        indices = self.ctx.buffer(index.tobytes()) if index is not None else None
        vao = self.ctx.vertex_array(
            self._program,
            [
                (floats, "3f 3f 2f 3f", "in_position", "in_normal", "in_uv", "in_colour"),
                (ints, "3i", "in_ids"),
            ],
            index_buffer=indices, index_element_size=4,
        )
        return tuple(b for b in (floats, ints, indices) if b is not None), vao

    def _upload_indexed(self, mesh: IndexedMesh):
        floats = self.ctx.buffer(mesh.floats.tobytes())
        ints = self.ctx.buffer(mesh.ints.tobytes())
        indices = self.ctx.buffer(mesh.indices.tobytes())
        vao = self.ctx.vertex_array(
            self._program,
            [(floats, "3f 2f 3f", "in_position", "in_uv", "in_colour"), (ints, "3i", "in_ids")],
            index_buffer=indices, index_element_size=4,
        )
        size, texels = face_texture(mesh.face_normals)
        self._face_normals = self.ctx.texture(size, 3, texels.tobytes(), dtype="f4")
        import moderngl

        self._face_normals.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self._program["face_normals"].value = 1
        return (floats, ints, indices), vao

    def _set_lighting(self, lighting) -> None:
        direction = np.asarray(lighting.direction, float)
        direction = direction / np.linalg.norm(direction)
        self._program["light_dir"].value = tuple(direction)
        self._program["light_colour"].value = tuple(float(c) for c in lighting.color)
        self._program["coefficients"].value = (lighting.ambient, lighting.diffuse, lighting.specular)

    def _target(self, width: int, height: int) -> _Target:
        key = (width, height)
        if key not in self._targets:
            ctx = self.ctx
            rgb, depth, body = ctx.renderbuffer(key, 3), ctx.renderbuffer(key, 1, dtype="f4"), ctx.renderbuffer(key, 1, dtype="i4")
            zbuffer = ctx.depth_renderbuffer(key)
            red, green, blue = (c / 255.0 for c in BACKGROUND_RGB)
            clears = (
                (ctx.framebuffer([rgb], zbuffer), (red, green, blue, 1.0)),
                (ctx.framebuffer([depth]), (float("inf"), 0.0, 0.0, 0.0)),
                (ctx.framebuffer([body]), (0.0, 0.0, 0.0, 0.0)),  # body + 1: 0 is background
            )
            self._targets[key] = _Target(ctx.framebuffer([rgb, depth, body], zbuffer), clears)
        return self._targets[key]

    # ---------------------------------------------------------------- drawing
    def render(self, camera: CameraConfig, cam_to_world: np.ndarray):
        """(rgb (H, W, 3) uint8, depth (H, W) float32 metres along the axis, inf on background,
        mask (H, W) int32 body ids, -1 on background)."""
        import moderngl

        matrix = world_to_clip(camera, cam_to_world)
        shape = (camera.height, camera.width)
        rgb, depth, mask = np.empty((*shape, 3), np.uint8), np.empty(shape, np.float32), np.empty(shape, np.int32)
        with context_lock(), self.ctx:
            ctx = self.ctx
            target = self._target(camera.width, camera.height)
            for framebuffer, colour in target.clears:
                framebuffer.clear(*colour, depth=1.0)  # no depth attachment: ignored
            target.framebuffer.use()
            ctx.enable(moderngl.DEPTH_TEST | moderngl.CULL_FACE)
            if not self.cull:
                ctx.disable(moderngl.CULL_FACE)
            # rows run top to bottom in the framebuffer (see world_to_clip): the image's
            # counter-clockwise triangles arrive clockwise
            ctx.front_face = "cw"
            ctx.cull_face = "back"
            self._program["world_to_clip"].write(matrix.T.astype(np.float32).tobytes())
            self._program["depth_step"].value = DEPTH_STEP_NDC
            self._textures.use(location=0)
            if self._face_normals is not None:
                assert self._chunks is not None  # an indexed mesh home is always chunked
                self._face_normals.use(location=1)
                first_face = self._program["first_face"]
                for first, count in self._chunks.visible(matrix):
                    first_face.value = first // 3
                    self._vao.render(moderngl.TRIANGLES, vertices=count, first=first)
            elif self._chunks is None:
                self._vao.render(moderngl.TRIANGLES)
            else:  # a mesh home: only the pieces the camera's frustum can see
                for first, count in self._chunks.visible(matrix):
                    self._vao.render(moderngl.TRIANGLES, vertices=count, first=first)
            fb = target.framebuffer
            fb.read_into(rgb, components=3, attachment=0, alignment=1)
            fb.read_into(depth, components=1, attachment=1, dtype="f4")
            fb.read_into(mask, components=1, attachment=2, dtype="i4")
        mask -= 1
        return rgb, depth, mask

    def close(self) -> None:
        if self.ctx is None:
            return
        with context_lock(), self.ctx:
            for target in self._targets.values():
                target.release()
            self._vao.release()
            for buffer in self._buffers:
                buffer.release()
            self._textures.release()
            if self._face_normals is not None:
                self._face_normals.release()
            self._program.release()
        self._targets.clear()
        self.ctx = None


def welded_corners(mesh: SceneMesh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(floats, ints, indices): the flat list's corners that carry the same bits in every
    attribute (position, normal, uv, colour, body, layer, tie rank) as one vertex, numbered by
    first use, and the index buffer that draws the same triangles in the same order. The vertex
    stage shades each vertex once (a bundled apartment: 41k corners, 13k vertices; 9.6 -> 8.3 ms
    a 512x288 frame on llvmpipe, docs/BENCHMARKS.md); every triangle gets the same numbers, so
    the pixels are the same (tests/sim/test_render_gl.py)."""
    floats, ints = np.ascontiguousarray(mesh.floats), np.ascontiguousarray(mesh.ints)
    words = [floats[:, k].view(np.uint32) for k in range(floats.shape[1])]
    words += [ints[:, k].view(np.uint32) for k in range(ints.shape[1])]
    vertex, first = _groups(words)
    return floats[first], ints[first], vertex.astype(np.uint32)


def _welded_flat_list(parts: Sequence[Part], body_of_owner: dict[str, int],
                      layer_of) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A box-built scene's flat list welded (`welded_corners`), from the disk cache when it holds
    it: building the list is 60-100 ms of a bundled apartment's ~0.25-0.3 s world (every worker
    of an eval builds its scenes again), reading it back ~2 ms. The same numbers either way."""
    name = flat_entry_name(parts, body_of_owner, tie_rank, layer_of)
    stored = read_flat_entry(name)
    if stored is not None:
        return stored
    flat = scene_mesh(parts, body_of_owner, layer_of, tie_rank)
    if not len(flat.floats):
        return flat.floats, flat.ints, np.zeros(0, np.uint32)
    floats, ints, indices = welded_corners(flat)
    save_flat_entry(name, floats, ints, indices)
    return floats, ints, indices


def _indexed_mesh(parts: Sequence[Part], body_of_owner: dict[str, int], image_layer) -> tuple[IndexedMesh, "Chunks"]:
    """A mesh home's triangles welded and chunked (gl_indexed.py), from the disk cache when it
    holds them."""
    name = indexed_entry_name(parts, body_of_owner, image_layer)
    stored = read_entry_mesh(name) if name is not None else None
    if stored is not None:
        mesh, (first, count, corners) = stored
        return mesh, Chunks(first, count, corners)
    faces = face_arrays(parts, body_of_owner, tie_rank, image_layer)
    order, chunks = chunk_order(faces.positions, cube_side(faces.positions), vertical=True)
    mesh = weld(faces, order)
    if name is not None:
        save_entry(name, mesh, (chunks.first, chunks.count, chunks.corners))
    return mesh, chunks


def indexed_entry_name(parts: Sequence[Part], body_of_owner: dict[str, int], image_layer) -> str | None:
    return entry_name(parts, body_of_owner, tie_rank, image_layer, ("cube", INDEXED_CHUNK_M, MAX_CHUNK_CELLS))


def cube_side(corners: np.ndarray) -> float:
    """INDEXED_CHUNK_M, doubled while the triangles' box would hold over MAX_CHUNK_CELLS cubes."""
    side = INDEXED_CHUNK_M
    if not len(corners):
        return side
    points = corners.reshape(-1, 3)
    extent = np.array([float(points[:, k].max() - points[:, k].min()) for k in range(3)])
    while np.prod(np.floor(extent / side) + 1) > MAX_CHUNK_CELLS:
        side *= 2
    return side


def tie_rank(body: int, link: int) -> int:
    return TIE_STEPS_PER_BODY * body + TIE_STEPS_PER_LINK * link


def _part_layer(layers: dict[TextureKey, int], part: Part) -> int:
    """The part's texture-array layer; -1 for a part drawn in its flat colour."""
    key = part_texture_key(part)
    return -1 if key is None else layers.get(key, -1)


def _texture_layers(parts: Sequence[Part]) -> dict[TextureKey, int]:
    """One texture-array layer per (pattern, colour), in order of first use."""
    layers: dict[TextureKey, int] = {}
    for part in parts:
        key = part_texture_key(part)
        if key is not None and key not in layers:
            layers[key] = len(layers)
    return layers


CHUNK_M = 2.0  # a mesh home's triangles are drawn in pieces of this square, culled by frustum
INDEXED_CHUNK_M = 0.5  # the indexed path's pieces: cubes of this side (the frustum leaves out more)
MAX_CHUNK_CELLS = 4096  # doubled until the home's box holds at most this many (draw calls stay few)


@dataclass(frozen=True)
class Chunks:
    """Vertex ranges of a mesh home's triangles grouped by floor square, with their boxes."""

    first: np.ndarray  # (C,) first vertex
    count: np.ndarray  # (C,) vertices
    corners: np.ndarray  # (C, 8, 4) homogeneous corners of each chunk's bounding box

    def visible(self, world_to_clip_matrix: np.ndarray) -> list[tuple[int, int]]:
        """(first, count) runs of the chunks not wholly outside one frustum plane, merged."""
        clip = self.corners @ world_to_clip_matrix.T  # (C, 8, 4)
        x, y, z, w = clip[..., 0], clip[..., 1], clip[..., 2], clip[..., 3]
        outside = ((x < -w).all(1) | (x > w).all(1) | (y < -w).all(1) | (y > w).all(1)
                   | (z < -w).all(1) | (z > w).all(1))
        first, count = self.first[~outside], self.count[~outside]
        if not len(first):
            return []
        # a chunk that starts where the one before it ends joins its run
        starts = np.flatnonzero(np.concatenate([[True], first[1:] != first[:-1] + count[:-1]]))
        return list(zip(first[starts].tolist(), np.add.reduceat(count, starts).tolist()))


def chunked(mesh: SceneMesh) -> tuple[SceneMesh, Chunks]:
    """The mesh's triangles reordered by CHUNK_M floor square (llvmpipe's vertex stage runs in
    one thread, so a scan's hundreds of thousands of triangles behind the camera cost as much
    as those in view), and the chunks."""
    order, chunks = chunk_order(mesh.floats[:, 0:3].reshape(-1, 3, 3))
    vertex_order = (order[:, None] * 3 + np.arange(3)).ravel()
    return SceneMesh(mesh.floats[vertex_order], mesh.ints[vertex_order]), chunks


def chunk_order(corners: np.ndarray, cell_m: float = CHUNK_M, vertical: bool = False) -> tuple[np.ndarray, Chunks]:
    """The triangles' order by the cell_m floor square of their centres (stable; `vertical`:
    by cube, so what lies above or below the view is left out too), and the chunks (vertex
    ranges of the reordered list, 3 a triangle) with their bounding boxes. `corners`: (T, 3, 3)."""
    centre = corners.mean(axis=1)
    cell = np.floor(centre[:, : 3 if vertical else 2] / cell_m).astype(np.int64)
    if not vertical:
        key = (cell[:, 0] - cell[:, 0].min()) * (int(cell[:, 1].max() - cell[:, 1].min()) + 1) + (cell[:, 1] - cell[:, 1].min())
    else:
        key = np.zeros(len(cell), np.int64)
        cell -= cell.min(axis=0) if len(cell) else 0
        for d in range(cell.shape[1]):
            key = key * (int(cell[:, d].max(initial=0)) + 1) + cell[:, d]
    order = np.argsort(key, kind="stable")
    key = key[order]
    starts = np.concatenate([[0], np.nonzero(np.diff(key))[0] + 1]).astype(np.int64)
    ends = np.concatenate([starts[1:], [len(key)]]).astype(np.int64)
    tri = corners[order]
    low = np.minimum(np.minimum(tri[:, 0], tri[:, 1]), tri[:, 2])  # exact, faster than min(axis=1)
    high = np.maximum(np.maximum(tri[:, 0], tri[:, 1]), tri[:, 2])
    lo = np.minimum.reduceat(low, starts, axis=0) if len(order) else np.zeros((0, 3))
    hi = np.maximum.reduceat(high, starts, axis=0) if len(order) else np.zeros((0, 3))
    boxes = [[[x, y, z, 1.0] for x in (a[0], b[0]) for y in (a[1], b[1]) for z in (a[2], b[2])]
             for a, b in zip(lo.tolist(), hi.tolist())]
    return order, Chunks(starts * 3, (ends - starts) * 3, np.asarray(boxes, float).reshape(-1, 8, 4))


MESH_TEXTURE_BYTES = 512 * 2**20  # all texture layers together, when a mesh home brings its own
MAX_LAYER_SIDE = 1024


def _mesh_images(parts: Sequence[Part], first: int) -> dict[int, tuple[np.ndarray, int]]:
    """id(image) -> (image, layer) for every base-colour texture of the mesh parts."""
    found: dict[int, tuple[np.ndarray, int]] = {}
    for part in parts:
        if part.shape == "mesh":
            for image in part.mesh.soup.textures:
                if id(image) not in found:
                    found[id(image)] = (image, first + len(found))
    return found


def _layer_side(procedural: Sequence[np.ndarray], images: Sequence[np.ndarray]) -> int:
    """The square side every layer is resampled to: the largest image's, a power of two, at
    most MAX_LAYER_SIDE, and small enough that all layers fit MESH_TEXTURE_BYTES."""
    largest = max(max(im.shape[:2]) for im in [*procedural, *images])
    side = 1 << max(0, int(np.ceil(np.log2(max(largest, 1)))))
    count = len(procedural) + len(images)
    while side > 16 and (side > MAX_LAYER_SIDE or count * side * side * 4 > MESH_TEXTURE_BYTES):
        side //= 2
    return side


def _resampled(image: np.ndarray, side: int) -> np.ndarray:
    """Nearest-texel resampling to side x side (uvs are relative: a stretch changes nothing)."""
    h, w = image.shape[:2]
    if (h, w) == (side, side):
        return image
    rows = (np.arange(side) * h // side).clip(0, h - 1)
    cols = (np.arange(side) * w // side).clip(0, w - 1)
    return np.ascontiguousarray(image[rows][:, cols])


def world_to_clip(camera: CameraConfig, cam_to_world: np.ndarray) -> np.ndarray:
    """(4, 4) world -> clip matrix for the camera's pinhole.

    The OpenCV camera frame (x right, y down, z forward) maps to NDC with y increasing with
    the image row, so framebuffer row 0 is image row 0 (no flip on readback). OpenGL samples
    pixel (u, v) at its centre u + 0.5, v + 0.5 in edge coordinates; shifting the principal
    point by half a pixel makes that centre look along ((u - cx) / fx, (v - cy) / fy), the
    intrinsics' convention (TinyRenderer's).
    """
    k = camera.intrinsics()
    w, h, near, far = camera.width, camera.height, camera.near, camera.far
    cx, cy = k.cx + 0.5, k.cy + 0.5
    projection = np.array(
        [
            [2 * k.fx / w, 0.0, 2 * cx / w - 1, 0.0],
            [0.0, 2 * k.fy / h, 2 * cy / h - 1, 0.0],
            [0.0, 0.0, (far + near) / (far - near), -2 * far * near / (far - near)],
            [0.0, 0.0, 1.0, 0.0],
        ]
    )
    return projection @ np.linalg.inv(cam_to_world)
