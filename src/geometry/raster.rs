//! CPU z-buffer rasterizer: depth, mesh id, triangle id and perspective-correct barycentric
//! weights per pixel, for one mesh or a scene of several meshes sharing one buffer.
//!
//! # Conventions
//!
//! * **Sampling**: pixel `(col, row)` is covered when its centre `u = col, v = row` (the
//!   convention of [`crate::geometry::camera`]) lies inside the projected triangle. Buffers are
//!   row-major, index `row * width + col`.
//! * **Fill rule**: top-left (as Direct3D and most GPUs): a centre exactly on an edge belongs to
//!   the triangle for which that edge is a *top* edge (horizontal, interior below) or a *left*
//!   edge (interior to its right). Coverage uses vertices snapped to 1/256 px and exact integer
//!   edge functions, so triangles sharing an edge draw each centre on it exactly once: a
//!   closed mesh has neither cracks nor double hits.
//! * **Depth** is the camera-frame `z` in metres (not the ray length). `1/z` is interpolated
//!   linearly in the image; the z test is strict (`<`), so on exact ties the first drawn wins.
//! * **Barycentrics** are the perspective-correct weights of the three vertices of
//!   `mesh.triangles()[triangle_id]`, in that order: the surface point seen at the pixel is
//!   `Σ wᵢ · pᵢ` in any frame, and so is every attribute that is affine on the triangle.
//! * **Near plane**: triangles are clipped in the camera frame at `z = near_m`: a triangle that
//!   crosses it is cut (its visible part drawn, with weights still relative to the original
//!   triangle) and nothing behind the plane is drawn. A guard band 2^20 px around the image
//!   clips triangles whose projection would be enormous (only near the near plane).
//! * **Culling**: off by default. With `cull_back_faces`, triangles whose vertices are not
//!   counter-clockwise seen from the camera (outward CCW meshes: the far side) are skipped.
//!
//! Work is split in two passes: every triangle is clipped and projected once, then horizontal
//! bands of the image are scan-converted in parallel (rayon), each drawing the triangles that
//! reach it in mesh order, so the image is the same for any number of threads. Each row's covered
//! span comes from the integer edge functions, stepped exactly from row to row, and the inner
//! loop over it steps f32 planes only, with no allocation per triangle (the
//! transformed vertices and projected triangles live in scratch vectors that the buffer keeps
//! between draws). Reuse one buffer ([`RasterBuffer::clear`]) to render many frames: it only
//! resets the rectangle that was drawn, and it spares the page faults of a fresh allocation.
//!
//! [`DepthBuffer`] draws the same depth, bit for bit, and nothing else: for what needs only
//! the rendered depth (the pipeline's `D_r`), a sixth of the bytes written and cleared.

mod clip;
mod triangle;

use nalgebra::Similarity3;
use rayon::prelude::*;

use self::clip::{ClipPlanes, ClipVertex, MAX_POLYGON};
use self::triangle::{Band, BandAttributes, ScreenTriangle, ScreenVertex, draw_triangle};
use super::{GeometryError, ImageSize, Intrinsics, TriMesh};

/// Mesh id and triangle id of a pixel that no triangle covers.
pub const NO_HIT: u32 = u32::MAX;

/// Bands smaller than this cost more in repeated triangle setup than they gain in balance.
const MIN_BAND_ROWS: usize = 16;

/// Largest image side the exact fixed-point edge functions allow.
const MAX_SIDE_PX: u32 = 1 << 20;

/// Options of [`RasterBuffer::draw`] and [`rasterize`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RasterConfig {
    /// Triangles are clipped at camera `z = near_m` (metres, finite, > 0). Default 1e-3.
    pub near_m: f64,
    /// Skip triangles that face away from the camera (for closed, outward CCW meshes this
    /// halves the work and does not change the image). Default false.
    pub cull_back_faces: bool,
}

impl Default for RasterConfig {
    fn default() -> Self {
        Self { near_m: 1e-3, cull_back_faces: false }
    }
}

/// What one pixel sees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    pub depth_m: f32,
    pub mesh_id: u32,
    pub triangle_id: u32,
    pub barycentric: [f32; 3],
}

/// A z-buffer with per-pixel ids and weights. Empty pixels have depth `f32::INFINITY`, ids
/// [`NO_HIT`] and weights `[0, 0, 0]`.
#[derive(Clone)]
pub struct RasterBuffer {
    size: ImageSize,
    depth_m: Vec<f32>,
    mesh_id: Vec<u32>,
    triangle_id: Vec<u32>,
    barycentric: Vec<[f32; 3]>,
    /// Where draws may have written since the last clear: all that `clear` must reset.
    dirty: PixelRect,
    setup: Setup,
}

/// A z-buffer of depth alone: [`RasterBuffer`]'s depth bit for bit (the same coverage, the same
/// arithmetic), without the ids and weights, so a draw writes and a clear resets 4 bytes per
/// pixel instead of 24. What needs only the rendered depth (the pipeline's `D_r`, depth metrics,
/// a scene depth map) draws into one of these. Empty pixels have depth `f32::INFINITY`; a drawn
/// pixel's depth is always finite.
#[derive(Clone)]
pub struct DepthBuffer {
    size: ImageSize,
    depth_m: Vec<f32>,
    dirty: PixelRect,
    setup: Setup,
}

/// What pass 1 of a draw keeps between draws to reuse the allocations: the mesh's vertices in
/// the camera frame, its projected and clipped triangles, and their row ranges
/// (`ScreenTriangle::rows`, a compact copy every band reads).
#[derive(Clone, Default)]
struct Setup {
    vertices: Vec<CameraVertex>,
    screen: Vec<ScreenTriangle>,
    screen_rows: Vec<(i64, i64)>,
}

/// A rectangle of pixels (inclusive bounds; empty when `col0 > col1`): what a draw's triangles
/// may touch, and a buffer's union of those since its last clear (all that `clear` must reset).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct PixelRect {
    col0: usize,
    col1: usize,
    row0: usize,
    row1: usize,
}

impl PixelRect {
    const EMPTY: Self = Self { col0: usize::MAX, col1: 0, row0: usize::MAX, row1: 0 };

    fn include(&mut self, other: &PixelRect) {
        self.col0 = self.col0.min(other.col0);
        self.col1 = self.col1.max(other.col1);
        self.row0 = self.row0.min(other.row0);
        self.row1 = self.row1.max(other.row1);
    }

    /// The rectangle, leaving this one empty; `None` when it was empty.
    fn take(&mut self) -> Option<PixelRect> {
        let rect = std::mem::replace(self, Self::EMPTY);
        (rect.col0 <= rect.col1 && rect.row0 <= rect.row1).then_some(rect)
    }
}

/// A mesh vertex in the camera frame, its outcode and (when in front of the near plane) its
/// projection.
#[derive(Debug, Clone, Copy, Default)]
struct CameraVertex {
    p: [f64; 3],
    outcode: u8,
    screen: ScreenVertex,
}

impl std::fmt::Debug for RasterBuffer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let covered = self.mesh_id.iter().filter(|&&m| m != NO_HIT).count();
        f.debug_struct("RasterBuffer").field("size", &self.size).field("covered_pixels", &covered).finish()
    }
}

impl RasterBuffer {
    /// An empty buffer.
    pub fn new(size: ImageSize) -> Self {
        let n = size.area();
        Self {
            size,
            depth_m: vec![f32::INFINITY; n],
            mesh_id: vec![NO_HIT; n],
            triangle_id: vec![NO_HIT; n],
            barycentric: vec![[0.0; 3]; n],
            dirty: PixelRect::EMPTY,
            setup: Setup::default(),
        }
    }

    /// Empties the buffer, keeping its allocations: reusing one buffer is much cheaper than a
    /// new one per frame (fresh pages cost more than the drawing). Only the rectangle that
    /// draws touched since the last clear is reset.
    pub fn clear(&mut self) {
        let Some(d) = self.dirty.take() else { return };
        let width = self.size.width as usize;
        let range = d.row0 * width..(d.row1 + 1) * width;
        let (col0, col1) = (d.col0, d.col1 + 1);
        // Rows in parallel, as the draws that dirtied them.
        self.depth_m[range.clone()]
            .par_chunks_mut(width)
            .zip(self.mesh_id[range.clone()].par_chunks_mut(width))
            .zip(self.triangle_id[range.clone()].par_chunks_mut(width))
            .zip(self.barycentric[range].par_chunks_mut(width))
            .with_min_len(MIN_BAND_ROWS)
            .for_each(|(((depth_m, mesh_id), triangle_id), barycentric)| {
                depth_m[col0..col1].fill(f32::INFINITY);
                mesh_id[col0..col1].fill(NO_HIT);
                triangle_id[col0..col1].fill(NO_HIT);
                // Flat, so the zero fill is a memset.
                barycentric[col0..col1].as_flattened_mut().fill(0.0);
            });
    }

    /// Z-buffers one mesh into the buffer (several meshes share one buffer: a scene).
    /// Barycentrics are perspective-correct weights of the triangle's vertices in the order of
    /// `mesh.triangles()[t]`, so an object-frame attribute interpolates as `Σ wᵢ · attrᵢ`.
    /// Clipped triangles keep weights with respect to the original triangle.
    ///
    /// Fails, drawing nothing, when `near_m` is not finite and positive, when the intrinsics
    /// carry an image size other than the buffer's, when `mesh_id` is [`NO_HIT`], when the
    /// mesh has `u32::MAX` triangles or more, when an image side exceeds 2^20 px, or when the
    /// transform makes a vertex non-finite.
    pub fn draw(
        &mut self,
        mesh: &TriMesh,
        camera_from_object: &Similarity3<f64>,
        intrinsics: &Intrinsics,
        mesh_id: u32,
        config: &RasterConfig,
    ) -> Result<(), GeometryError> {
        if mesh_id == NO_HIT {
            return Err(GeometryError::InvalidRaster(format!("mesh id {NO_HIT} is reserved for empty pixels")));
        }
        let Some(bands) = self.setup.prepare(mesh, camera_from_object, intrinsics, self.size, config)? else {
            return Ok(());
        };
        self.dirty.include(&bands.rect);
        let (range, chunk) = (bands.range.clone(), bands.chunk);
        let setup = &self.setup;
        self.depth_m[range.clone()]
            .par_chunks_mut(chunk)
            .zip(self.mesh_id[range.clone()].par_chunks_mut(chunk))
            .zip(self.triangle_id[range.clone()].par_chunks_mut(chunk))
            .zip(self.barycentric[range].par_chunks_mut(chunk))
            .enumerate()
            .for_each(|(i, (((depth_m, mesh_ids), triangle_ids), barycentric))| {
                let attributes = Some(BandAttributes { mesh_id: mesh_ids, triangle_id: triangle_ids, barycentric });
                setup.draw_band(&mut bands.band(i, depth_m, attributes), mesh_id);
            });
        Ok(())
    }

    pub fn size(&self) -> ImageSize {
        self.size
    }

    /// Camera-frame depth in metres, `f32::INFINITY` where empty.
    pub fn depth_m(&self) -> &[f32] {
        &self.depth_m
    }

    /// Mesh id per pixel, [`NO_HIT`] where empty.
    pub fn mesh_id(&self) -> &[u32] {
        &self.mesh_id
    }

    /// Triangle index (into the drawn mesh's `triangles()`) per pixel, [`NO_HIT`] where empty.
    pub fn triangle_id(&self) -> &[u32] {
        &self.triangle_id
    }

    /// Perspective-correct vertex weights per pixel (sum 1), `[0, 0, 0]` where empty.
    pub fn barycentric(&self) -> &[[f32; 3]] {
        &self.barycentric
    }

    /// What pixel `(col, row)` sees; `None` when empty or outside the image.
    pub fn hit(&self, col: u32, row: u32) -> Option<Hit> {
        if col >= self.size.width || row >= self.size.height {
            return None;
        }
        let i = row as usize * self.size.width as usize + col as usize;
        (self.mesh_id[i] != NO_HIT).then(|| Hit {
            depth_m: self.depth_m[i],
            mesh_id: self.mesh_id[i],
            triangle_id: self.triangle_id[i],
            barycentric: self.barycentric[i],
        })
    }
}

impl std::fmt::Debug for DepthBuffer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let covered = self.depth_m.iter().filter(|d| d.is_finite()).count();
        f.debug_struct("DepthBuffer").field("size", &self.size).field("covered_pixels", &covered).finish()
    }
}

impl DepthBuffer {
    /// An empty buffer.
    pub fn new(size: ImageSize) -> Self {
        Self { size, depth_m: vec![f32::INFINITY; size.area()], dirty: PixelRect::EMPTY, setup: Setup::default() }
    }

    /// Empties the buffer, keeping its allocation; only the rectangle that draws touched since
    /// the last clear is reset (as [`RasterBuffer::clear`]).
    pub fn clear(&mut self) {
        let Some(d) = self.dirty.take() else { return };
        let width = self.size.width as usize;
        let (col0, col1) = (d.col0, d.col1 + 1);
        self.depth_m[d.row0 * width..(d.row1 + 1) * width]
            .par_chunks_mut(width)
            .with_min_len(MIN_BAND_ROWS)
            .for_each(|row| row[col0..col1].fill(f32::INFINITY));
    }

    /// Z-buffers one mesh into the buffer, as [`RasterBuffer::draw`] does (same conventions,
    /// same failures, none for a mesh id), keeping only the depth.
    pub fn draw(
        &mut self,
        mesh: &TriMesh,
        camera_from_object: &Similarity3<f64>,
        intrinsics: &Intrinsics,
        config: &RasterConfig,
    ) -> Result<(), GeometryError> {
        let Some(bands) = self.setup.prepare(mesh, camera_from_object, intrinsics, self.size, config)? else {
            return Ok(());
        };
        self.dirty.include(&bands.rect);
        let setup = &self.setup;
        self.depth_m[bands.range.clone()].par_chunks_mut(bands.chunk).enumerate().for_each(|(i, depth_m)| {
            // No mesh id is stored.
            setup.draw_band(&mut bands.band(i, depth_m, None), 0);
        });
        Ok(())
    }

    pub fn size(&self) -> ImageSize {
        self.size
    }

    /// Camera-frame depth in metres, `f32::INFINITY` where empty.
    pub fn depth_m(&self) -> &[f32] {
        &self.depth_m
    }

    /// The depth pixel `(col, row)` sees, in metres; `None` when empty or outside the image.
    pub fn depth_at(&self, col: u32, row: u32) -> Option<f32> {
        if col >= self.size.width || row >= self.size.height {
            return None;
        }
        Some(self.depth_m[row as usize * self.size.width as usize + col as usize]).filter(|d| d.is_finite())
    }
}

/// How pass 2 splits a draw's rows into bands (about four per thread): the rectangle the
/// triangles may touch, the buffer index range of its rows, and the elements per band.
struct Bands {
    rect: PixelRect,
    range: std::ops::Range<usize>,
    chunk: usize,
    width: usize,
}

impl Bands {
    fn new(rect: PixelRect, width: usize) -> Self {
        let rows_per_band = (rect.row1 - rect.row0 + 1).div_ceil(4 * rayon::current_num_threads()).max(MIN_BAND_ROWS);
        Self { range: rect.row0 * width..(rect.row1 + 1) * width, chunk: rows_per_band * width, width, rect }
    }

    /// Band `i`, whose depth chunk (and attribute chunks) the caller split off at `chunk`.
    fn band<'a>(&self, i: usize, depth_m: &'a mut [f32], attributes: Option<BandAttributes<'a>>) -> Band<'a> {
        Band { width: self.width, row0: self.rect.row0 + i * (self.chunk / self.width), depth_m, attributes }
    }
}

impl Setup {
    /// Pass 1: checks the draw (see [`RasterBuffer::draw`]), moves the vertices to the camera
    /// frame, and clips and projects every triangle once, in mesh order. Returns the bands of the
    /// rectangle the triangles may touch, or `None` when none survives. Fails before any pixel is
    /// written.
    fn prepare(
        &mut self,
        mesh: &TriMesh,
        camera_from_object: &Similarity3<f64>,
        intrinsics: &Intrinsics,
        size: ImageSize,
        config: &RasterConfig,
    ) -> Result<Option<Bands>, GeometryError> {
        validate(mesh, intrinsics, size, config)?;
        let (fx, fy, cx, cy) = (intrinsics.fx(), intrinsics.fy(), intrinsics.cx(), intrinsics.cy());
        let planes = ClipPlanes::new(fx, fy, cx, cy, size.width, size.height, config.near_m);

        let m = camera_from_object.to_homogeneous();
        self.vertices.clear();
        self.vertices.reserve(mesh.positions().len());
        for (i, q) in mesh.positions().iter().enumerate() {
            let p = [0, 1, 2].map(|r| m[(r, 0)] * q.x + m[(r, 1)] * q.y + m[(r, 2)] * q.z + m[(r, 3)]);
            if !p.iter().all(|c| c.is_finite()) {
                return Err(GeometryError::NonFinite(format!("vertex {i} in the camera frame")));
            }
            let outcode = planes.outcode(&p);
            let screen = if outcode == 0 { ScreenVertex::project(&p, fx, fy, cx, cy) } else { ScreenVertex::default() };
            self.vertices.push(CameraVertex { p, outcode, screen });
        }

        let (width, height) = (size.width, size.height);
        let cull = config.cull_back_faces;
        let vertices = &self.vertices;
        let screen = &mut self.screen;
        screen.clear();
        let mut polygon = [ClipVertex::default(); MAX_POLYGON];
        for (t, tri) in mesh.triangles().iter().enumerate() {
            let tri_vertices = tri.map(|i| &vertices[i as usize]);
            let [a, b, c] = tri_vertices;
            if a.outcode & b.outcode & c.outcode != 0 {
                continue;
            }
            let mask = a.outcode | b.outcode | c.outcode;
            // t < NO_HIT: checked by `validate`.
            let triangle_id = t as u32;
            if mask == 0 {
                let projected = [a.screen, b.screen, c.screen];
                screen.extend(ScreenTriangle::new(projected, None, triangle_id, cull, width, height));
                continue;
            }
            let corners = [0, 1, 2].map(|k| {
                let mut w = [0.0; 3];
                w[k] = 1.0;
                ClipVertex { p: tri_vertices[k].p, w }
            });
            let n = planes.clip(corners, mask, &mut polygon);
            if n < 3 {
                continue;
            }
            let projected = |k: usize| ScreenVertex::project(&polygon[k].p, fx, fy, cx, cy);
            let weights = |k: usize| polygon[k].w.map(|w| w as f32);
            for k in 1..n - 1 {
                let fan = [projected(0), projected(k), projected(k + 1)];
                let w = [weights(0), weights(k), weights(k + 1)];
                screen.extend(ScreenTriangle::new(fan, Some(w), triangle_id, cull, width, height));
            }
        }
        let Some((row0, row1)) = screen.iter().fold(None, |acc: Option<(i64, i64)>, t| {
            Some(acc.map_or(t.rows, |(r0, r1)| (r0.min(t.rows.0), r1.max(t.rows.1))))
        }) else {
            return Ok(None);
        };
        let (col0, col1) = screen.iter().fold((i64::MAX, i64::MIN), |(c0, c1), t| (c0.min(t.cols.0), c1.max(t.cols.1)));
        self.screen_rows.clear();
        self.screen_rows.extend(screen.iter().map(|t| t.rows));
        // Screen triangles' boxes are clipped to the image: the bounds are ≥ 0.
        let rect = PixelRect { col0: col0 as usize, col1: col1 as usize, row0: row0 as usize, row1: row1 as usize };
        Ok(Some(Bands::new(rect, size.width as usize)))
    }

    /// Pass 2 for one band: the triangles that reach it, in mesh order (so the image does not
    /// depend on the number of threads).
    fn draw_band(&self, band: &mut Band<'_>, mesh_id: u32) {
        let band_row0 = band.row0 as i64;
        let band_row1 = band_row0 + (band.depth_m.len() / band.width) as i64 - 1;
        for (t, rows) in self.screen.iter().zip(&self.screen_rows) {
            if rows.0 <= band_row1 && rows.1 >= band_row0 {
                draw_triangle(band, t, mesh_id);
            }
        }
    }
}

fn validate(mesh: &TriMesh, intrinsics: &Intrinsics, size: ImageSize, config: &RasterConfig) -> Result<(), GeometryError> {
    if !(config.near_m.is_finite() && config.near_m > 0.0) {
        return Err(GeometryError::InvalidConfig(format!("near_m must be finite and > 0, got {}", config.near_m)));
    }
    if let Some(k_size) = intrinsics.size()
        && k_size != size
    {
        return Err(GeometryError::InvalidRaster(format!(
            "intrinsics are for {}x{} but the buffer is {}x{}",
            k_size.width, k_size.height, size.width, size.height
        )));
    }
    if mesh.triangles().len() >= NO_HIT as usize {
        return Err(GeometryError::InvalidRaster(format!("{} triangles do not fit u32 ids", mesh.triangles().len())));
    }
    if size.width > MAX_SIDE_PX || size.height > MAX_SIDE_PX {
        return Err(GeometryError::InvalidRaster(format!("image {}x{} exceeds {MAX_SIDE_PX} px per side", size.width, size.height)));
    }
    Ok(())
}

/// Rasterizes one mesh (mesh id 0) into a new buffer of `size`.
pub fn rasterize(
    mesh: &TriMesh,
    camera_from_object: &Similarity3<f64>,
    intrinsics: &Intrinsics,
    size: ImageSize,
    config: &RasterConfig,
) -> Result<RasterBuffer, GeometryError> {
    let mut buffer = RasterBuffer::new(size);
    buffer.draw(mesh, camera_from_object, intrinsics, 0, config)?;
    Ok(buffer)
}

#[cfg(test)]
mod tests;
