//! Mask clean-up (opening, closing), connected components and per-blob geometry.
//!
//! Written in plain Rust rather than with OpenCV so the omni loop owns every buffer and the hot
//! loops are row-wise slice operations the compiler vectorises; the results equal OpenCV's
//! (`morphologyEx` with the default border, `connectedComponentsWithStats` 8-connected,
//! `minAreaRect`), which `tests/omni_pipeline.rs` checks on random and real masks.
//!
//! - Morphology: erosion/dilation with a square or elliptical structuring element (OpenCV's
//!   `getStructuringElement` shapes) on the mask packed 64 pixels per word: a horizontal AND/OR of
//!   shifted words per distinct kernel row span, then a vertical AND/OR over the kernel rows;
//!   pixels outside the image are neutral (OpenCV's default border).
//! - Components: runs found with `trailing_zeros` on the packed rows (empty background costs a
//!   word test per 64 pixels), labelled with union–find on runs (8-connectivity). Blobs are listed
//!   in raster order of their first pixel (OpenCV's label numbering may differ; the sets agree).
//! - Geometry: the convex hull of the silhouette's pixel *corners* is built from the leftmost and
//!   rightmost corner of every pixel level (O(height) per blob, exact in integers), and the
//!   minimum-area rectangle comes from rotating calipers on that hull.

use thiserror::Error;

use crate::geom::{Point2, Rect, RotatedRect};
use crate::image::GrayImage;

/// One connected foreground region of a cleaned mask.
#[derive(Debug, Clone, PartialEq)]
pub struct Blob {
    /// Pixel count of the silhouette.
    pub area: u32,
    /// Mean of the pixel centres (pixel (i, j) has centre (i + 0.5, j + 0.5)).
    pub centroid: Point2,
    /// Upright bounding rectangle in pixel-edge coordinates (a single pixel at (i, j) is
    /// `Rect { x: i, y: j, w: 1, h: 1 }`).
    pub bbox: Rect,
    /// Minimum-area rotated rectangle around the silhouette (pixel-edge coordinates).
    pub min_rect: RotatedRect,
    /// Convex hull of the silhouette's pixel corners, counter-clockwise on screen; lets callers
    /// measure extents along any direction (e.g. radial) without the pixel list.
    pub hull: Vec<Point2>,
}

/// Errors of clean-up and blob extraction; each names the sizes or the field at fault.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum BlobError {
    /// A mask whose buffer length does not match its width × height.
    #[error("mask buffer holds {len} bytes, but {width}x{height} needs {}", width * height)]
    BadBuffer { width: usize, height: usize, len: usize },
    /// A clean-up parameter outside its valid range.
    #[error("invalid clean-up parameter {field} = {value}: {why}")]
    InvalidParam { field: &'static str, value: u64, why: &'static str },
}

/// Structuring-element shape (as OpenCV's `MORPH_RECT` / `MORPH_ELLIPSE`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum KernelShape {
    #[default]
    Square,
    /// OpenCV's ellipse inscribed in the square (3x3 is a cross).
    Ellipse,
}

/// Clean-up parameters: opening then closing, then the area filter.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CleanupParams {
    /// Opening kernel size in px (removes specks); 0 skips the opening.
    pub open_size: usize,
    /// Closing kernel size in px (fills pin holes and small gaps); 0 skips the closing.
    pub close_size: usize,
    pub shape: KernelShape,
    /// Blobs with fewer pixels are dropped (cats, dogs, noise) and erased from the cleaned mask.
    pub min_area: u32,
}

impl Default for CleanupParams {
    fn default() -> Self {
        Self { open_size: 3, close_size: 3, shape: KernelShape::Square, min_area: 40 }
    }
}

/// Largest kernel accepted (bigger ones are never useful on 528x480 omni frames).
const MAX_KERNEL: usize = 63;

impl CleanupParams {
    /// Checks the ranges (called by [`BlobExtractor::new`]).
    pub fn validate(&self) -> Result<(), BlobError> {
        for (field, v) in [("open_size", self.open_size), ("close_size", self.close_size)] {
            if v > MAX_KERNEL {
                return Err(BlobError::InvalidParam { field, value: v as u64, why: "must be at most 63" });
            }
        }
        Ok(())
    }
}

/// A structuring element as one horizontal span `[a, b]` (offsets from the anchor) per row `dy`.
#[derive(Debug, Clone, PartialEq)]
struct Kernel {
    rows: Vec<(isize, isize, isize)>,
    /// Distinct spans, and for each row the index of its span.
    spans: Vec<(isize, isize)>,
    row_span: Vec<usize>,
}

impl Kernel {
    /// OpenCV's `getStructuringElement(shape, (size, size))` with the default anchor (centre).
    fn new(shape: KernelShape, size: usize) -> Self {
        let n = size as isize;
        let (r, c) = (n / 2, n / 2);
        let mut rows = Vec::new();
        for i in 0..n {
            let dy = i - r;
            let (j1, j2) = match shape {
                KernelShape::Square => (0, n),
                KernelShape::Ellipse => {
                    let inv_r2 = if r > 0 { 1.0 / (r * r) as f64 } else { 0.0 };
                    // saturate_cast<int> rounds half to even.
                    let dx = (c as f64 * (((r * r - dy * dy) as f64) * inv_r2).sqrt()).round_ties_even() as isize;
                    ((c - dx).max(0), (c + dx + 1).min(n))
                }
            };
            if j2 > j1 {
                rows.push((dy, j1 - c, j2 - 1 - c));
            }
        }
        let mut spans: Vec<(isize, isize)> = Vec::new();
        let mut row_span = Vec::new();
        for &(_, a, b) in &rows {
            let k = spans.iter().position(|&s| s == (a, b)).unwrap_or_else(|| {
                spans.push((a, b));
                spans.len() - 1
            });
            row_span.push(k);
        }
        Self { rows, spans, row_span }
    }
}

/// One horizontal run of foreground pixels `[x0, x1]` (inclusive) in row `y`.
#[derive(Debug, Clone, Copy)]
struct Run {
    y: u32,
    x0: u32,
    x1: u32,
}

/// Per-component statistics while labelling.
#[derive(Debug, Clone, Copy)]
struct Stats {
    area: u64,
    sum_x: u64,
    sum_y: u64,
    x0: u32,
    y0: u32,
    x1: u32,
    y1: u32,
    /// Offset of this component's per-row extremes in `BlobExtractor::ext`.
    ext_off: usize,
}

/// Clean-up and blob extraction with reusable buffers (one per omni loop, single-threaded).
#[derive(Debug, Clone)]
pub struct BlobExtractor {
    params: CleanupParams,
    open_k: Kernel,
    close_k: Kernel,
    cleaned: GrayImage,
    /// The mask packed 64 pixels per word (bit k of word j = pixel 64j + k), `stride` words a
    /// row, padding bits 0; `bits` holds the result, `tmp` the intermediate.
    bits: Vec<u64>,
    tmp: Vec<u64>,
    stride: usize,
    /// Horizontal min/max rows (packed), one image per distinct kernel span.
    hbuf: Vec<Vec<u64>>,
    /// Whether `cleaned` holds the bytes of the current bit planes.
    bytes_valid: bool,
    /// Padding bits of a packed row (1 = beyond the width).
    pad: Vec<u64>,
    /// Largest |horizontal offset| of the kernels (minimum padding per row).
    max_off: usize,
    runs: Vec<Run>,
    parent: Vec<u32>,
    label: Vec<u32>,
    row_start: Vec<u32>,
    stats: Vec<Stats>,
    /// Per component and row: (leftmost pixel x, rightmost pixel x + 1).
    ext: Vec<(i32, i32)>,
    pts: Vec<(i64, i64)>,
    hull: Vec<(i64, i64)>,
    /// Blob pool: the first `count` are this frame's; the rest keep their hull allocations.
    pool: Vec<Blob>,
    count: usize,
    /// Component count before the area filter (for diagnostics and tests).
    components: usize,
}

impl BlobExtractor {
    pub fn new(params: CleanupParams) -> Result<Self, BlobError> {
        params.validate()?;
        let open_k = Kernel::new(params.shape, params.open_size);
        let close_k = Kernel::new(params.shape, params.close_size);
        Ok(Self {
            params,
            cleaned: GrayImage::new(0, 0),
            bits: Vec::new(),
            tmp: Vec::new(),
            stride: 0,
            hbuf: Vec::new(),
            bytes_valid: false,
            pad: Vec::new(),
            max_off: [&open_k, &close_k]
                .iter()
                .flat_map(|k| k.spans.iter().map(|&(a, b)| a.unsigned_abs().max(b.unsigned_abs())))
                .max()
                .unwrap_or(0),
            runs: Vec::new(),
            parent: Vec::new(),
            label: Vec::new(),
            row_start: Vec::new(),
            stats: Vec::new(),
            ext: Vec::new(),
            pts: Vec::new(),
            hull: Vec::new(),
            pool: Vec::new(),
            count: 0,
            components: 0,
            open_k,
            close_k,
        })
    }

    pub fn params(&self) -> &CleanupParams {
        &self.params
    }

    /// Clean-up and labelling in one call: the blobs of `mask` (non-zero = foreground).
    pub fn extract(&mut self, mask: &GrayImage) -> Result<&[Blob], BlobError> {
        self.clean(mask)?;
        Ok(self.label())
    }

    /// Opening then closing of `mask` into [`BlobExtractor::cleaned_mask`] (0 / 255).
    pub fn clean(&mut self, mask: &GrayImage) -> Result<(), BlobError> {
        let (w, h) = (mask.width, mask.height);
        if mask.data.len() != w * h {
            return Err(BlobError::BadBuffer { width: w, height: h, len: mask.data.len() });
        }
        self.cleaned.width = w;
        self.cleaned.height = h;
        self.cleaned.data.resize(w * h, 0);
        // Room for the widest kernel offset in every row's padding (see `morph`).
        let stride = (w + self.max_off).div_ceil(64);
        self.stride = stride;
        self.pad.clear();
        self.pad.extend((0..stride).map(|j| {
            let lo = j * 64;
            if lo >= w {
                !0u64
            } else if lo + 64 <= w {
                0
            } else {
                !0u64 << (w - lo)
            }
        }));
        self.bits.resize(stride * h, 0);
        self.tmp.resize(stride * h, 0);
        let nspan = self.open_k.spans.len().max(self.close_k.spans.len());
        self.hbuf.resize_with(nspan, Vec::new);
        for b in &mut self.hbuf {
            b.resize(stride * h, 0);
        }
        if w == 0 || h == 0 {
            return Ok(());
        }
        pack(&mask.data, w, stride, &mut self.bits);
        let (c, t, hb, pad) = (&mut self.bits, &mut self.tmp, &mut self.hbuf, &self.pad);
        if self.params.open_size > 0 {
            morph::<true>(c, t, (stride, h), &self.open_k, hb, pad);
            morph::<false>(t, c, (stride, h), &self.open_k, hb, pad);
        }
        if self.params.close_size > 0 {
            morph::<false>(c, t, (stride, h), &self.close_k, hb, pad);
            morph::<true>(t, c, (stride, h), &self.close_k, hb, pad);
        }
        self.bytes_valid = false;
        Ok(())
    }

    /// Labels the cleaned mask, drops blobs below `min_area` (erasing them from the cleaned
    /// mask) and measures the rest. Call after [`BlobExtractor::clean`].
    pub fn label(&mut self) -> &[Blob] {
        let (w, h) = (self.cleaned.width, self.cleaned.height);
        self.find_runs(w, h);
        self.union_runs();
        self.component_stats();
        self.count = 0;
        let min_area = self.params.min_area as u64;
        for c in 0..self.stats.len() {
            let s = self.stats[c];
            if s.area < min_area {
                continue;
            }
            self.measure(c);
        }
        if self.count < self.components {
            self.erase_small(min_area);
        }
        &self.pool[..self.count]
    }

    /// The cleaned mask of the last frame as 0 / 255 bytes (after the area filter once
    /// [`BlobExtractor::label`] ran). Unpacked from the bit planes on the first call per frame,
    /// so a loop that never looks at it does not pay for it.
    pub fn cleaned_mask(&mut self) -> &GrayImage {
        if !self.bytes_valid {
            let (w, s) = (self.cleaned.width, self.stride);
            if w > 0 && s > 0 {
                unpack(&self.bits, w, s, &mut self.cleaned.data);
            }
            self.bytes_valid = true;
        }
        &self.cleaned
    }

    /// The blobs of the last frame.
    pub fn blobs(&self) -> &[Blob] {
        &self.pool[..self.count]
    }

    /// Connected components found in the last frame before the area filter.
    pub fn component_count(&self) -> usize {
        self.components
    }

    fn find_runs(&mut self, w: usize, h: usize) {
        self.runs.clear();
        self.row_start.clear();
        let stride = self.stride.max(1);
        for (y, row) in self.bits.chunks_exact(stride).take(h).enumerate() {
            self.row_start.push(self.runs.len() as u32);
            let mut x = 0usize;
            while let Some(x0) = next_bit(row, x, true) {
                let end = next_bit(row, x0, false).unwrap_or(w).min(w);
                self.runs.push(Run { y: y as u32, x0: x0 as u32, x1: (end - 1) as u32 });
                x = end;
                if x >= w {
                    break;
                }
            }
        }
        self.row_start.push(self.runs.len() as u32);
    }

    /// Union–find over runs: a run joins every run of the previous row it touches 8-connectedly.
    fn union_runs(&mut self) {
        let n = self.runs.len();
        self.parent.clear();
        self.parent.extend(0..n as u32);
        for y in 1..self.row_start.len().saturating_sub(1) {
            let (p0, p1) = (self.row_start[y - 1] as usize, self.row_start[y] as usize);
            let c1 = self.row_start[y + 1] as usize;
            let mut j = p0;
            for r in p1..c1 {
                let run = self.runs[r];
                while j < p1 && self.runs[j].x1 + 1 < run.x0 {
                    j += 1;
                }
                let mut k = j;
                while k < p1 && self.runs[k].x0 <= run.x1 + 1 {
                    union(&mut self.parent, r as u32, k as u32);
                    k += 1;
                }
            }
        }
    }

    /// Final labels (raster order of first pixel) and per-component statistics.
    fn component_stats(&mut self) {
        let n = self.runs.len();
        self.label.clear();
        self.label.resize(n, 0);
        self.stats.clear();
        for i in 0..n {
            let root = find(&mut self.parent, i as u32) as usize;
            let run = self.runs[i];
            let lab = if root == i {
                self.stats.push(Stats {
                    area: 0,
                    sum_x: 0,
                    sum_y: 0,
                    x0: run.x0,
                    y0: run.y,
                    x1: run.x1,
                    y1: run.y,
                    ext_off: 0,
                });
                (self.stats.len() - 1) as u32
            } else {
                self.label[root]
            };
            self.label[i] = lab;
            let s = &mut self.stats[lab as usize];
            let len = (run.x1 - run.x0 + 1) as u64;
            s.area += len;
            s.sum_x += (run.x0 as u64 + run.x1 as u64) * len / 2;
            s.sum_y += run.y as u64 * len;
            s.x0 = s.x0.min(run.x0);
            s.x1 = s.x1.max(run.x1);
            s.y1 = run.y;
        }
        self.components = self.stats.len();
        // Per-row extremes of every component, in one flat buffer.
        let mut off = 0usize;
        for s in &mut self.stats {
            s.ext_off = off;
            off += (s.y1 - s.y0 + 1) as usize;
        }
        self.ext.clear();
        self.ext.resize(off, (i32::MAX, i32::MIN));
        for (run, &lab) in self.runs.iter().zip(&self.label) {
            let s = &self.stats[lab as usize];
            let e = &mut self.ext[s.ext_off + (run.y - s.y0) as usize];
            e.0 = e.0.min(run.x0 as i32);
            e.1 = e.1.max(run.x1 as i32 + 1);
        }
    }

    /// Hull, rotated rectangle, bbox and centroid of component `c` into the next pool slot.
    fn measure(&mut self, c: usize) {
        let s = self.stats[c];
        let rows = (s.y1 - s.y0 + 1) as usize;
        let ext = &self.ext[s.ext_off..s.ext_off + rows];
        // Pixel-corner levels Y = y0 ..= y1 + 1: extremes of the rows above and below.
        self.pts.clear();
        for lev in 0..=rows {
            let above = if lev > 0 { ext[lev - 1] } else { (i32::MAX, i32::MIN) };
            let below = if lev < rows { ext[lev] } else { (i32::MAX, i32::MIN) };
            let y = (s.y0 as usize + lev) as i64;
            let (l, r) = (above.0.min(below.0) as i64, above.1.max(below.1) as i64);
            self.pts.push((l, y));
            self.pts.push((r, y));
        }
        convex_hull_sorted(&self.pts, &mut self.hull);
        let min_rect = min_area_rect(&self.hull);
        if self.count == self.pool.len() {
            self.pool.push(Blob {
                area: 0,
                centroid: Point2::default(),
                bbox: Rect::default(),
                min_rect,
                hull: Vec::new(),
            });
        }
        let b = &mut self.pool[self.count];
        self.count += 1;
        let a = s.area as f64;
        b.area = s.area as u32;
        b.centroid = Point2::new(s.sum_x as f64 / a + 0.5, s.sum_y as f64 / a + 0.5);
        b.bbox = Rect::new(s.x0 as f64, s.y0 as f64, (s.x1 - s.x0 + 1) as f64, (s.y1 - s.y0 + 1) as f64);
        b.min_rect = min_rect;
        b.hull.clear();
        // The hull is counter-clockwise in the y-up sense; on screen (y down) that is clockwise,
        // so list it backwards.
        b.hull.extend(self.hull.iter().rev().map(|&(x, y)| Point2::new(x as f64, y as f64)));
    }

    fn erase_small(&mut self, min_area: u64) {
        let stride = self.stride;
        for (run, &lab) in self.runs.iter().zip(&self.label) {
            if self.stats[lab as usize].area < min_area {
                let row = &mut self.bits[run.y as usize * stride..(run.y as usize + 1) * stride];
                clear_bits(row, run.x0 as usize, run.x1 as usize + 1);
            }
        }
        self.bytes_valid = false;
    }
}

/// First pixel at or after `from` whose bit is `set` (padding bits are 0, so a search for a
/// clear bit stops at the row end when the width is not a multiple of 64).
#[inline]
fn next_bit(row: &[u64], from: usize, set: bool) -> Option<usize> {
    let mut j = from / 64;
    let get = |j: usize| if set { row[j] } else { !row[j] };
    if j >= row.len() {
        return None;
    }
    let mut word = get(j) & (!0u64 << (from % 64));
    while word == 0 {
        j += 1;
        if j >= row.len() {
            return None;
        }
        word = get(j);
    }
    Some(j * 64 + word.trailing_zeros() as usize)
}

/// Packs non-zero bytes to bits, 8 pixels at a time (SWAR: the high bit of each byte says
/// "non-zero", a multiply gathers the eight high bits into one byte).
fn pack(data: &[u8], w: usize, stride: usize, bits: &mut [u64]) {
    const LO7: u64 = 0x7F7F_7F7F_7F7F_7F7F;
    const ONES: u64 = 0x0101_0101_0101_0101;
    const GATHER: u64 = 0x0102_0408_1020_4080;
    let gather8 = |c: &[u8]| {
        let mut a = [0u8; 8];
        a.copy_from_slice(c);
        let x = u64::from_le_bytes(a);
        (((x & LO7).wrapping_add(LO7) | x) >> 7 & ONES).wrapping_mul(GATHER) >> 56
    };
    for (row, brow) in data.chunks_exact(w).zip(bits.chunks_exact_mut(stride)) {
        brow.fill(0);
        let mut c64 = row.chunks_exact(64);
        // One word per 64 pixels, accumulated in a register (no store-to-load chain).
        for (word, c) in brow.iter_mut().zip(&mut c64) {
            let mut v = 0u64;
            for (i, c8) in c.chunks_exact(8).enumerate() {
                v |= gather8(c8) << (8 * i);
            }
            *word = v;
        }
        let rest = c64.remainder();
        let done = w - rest.len();
        let mut v = 0u64;
        for (i, &p) in rest.iter().enumerate() {
            v |= ((p != 0) as u64) << i;
        }
        if !rest.is_empty() {
            brow[done / 64] = v;
        }
    }
}

/// Clears pixels `x0..x1` of a packed row.
fn clear_bits(row: &mut [u64], x0: usize, x1: usize) {
    let mut x = x0;
    while x < x1 {
        let (j, b) = (x / 64, x % 64);
        let n = (64 - b).min(x1 - x);
        let m = if n == 64 { !0u64 } else { ((1u64 << n) - 1) << b };
        row[j] &= !m;
        x += n;
    }
}

/// Bits back to 0 / 255 bytes, 8 pixels per table look-up.
fn unpack(bits: &[u64], w: usize, stride: usize, data: &mut [u8]) {
    const fn spread() -> [u64; 256] {
        let mut t = [0u64; 256];
        let mut b = 0;
        while b < 256 {
            let mut k = 0;
            while k < 8 {
                if b >> k & 1 == 1 {
                    t[b] |= 0xFF << (8 * k);
                }
                k += 1;
            }
            b += 1;
        }
        t
    }
    static SPREAD: [u64; 256] = spread();
    for (row, brow) in data.chunks_exact_mut(w).zip(bits.chunks_exact(stride)) {
        let mut c8 = row.chunks_exact_mut(8);
        for (k, c) in (&mut c8).enumerate() {
            let byte = (brow[k / 8] >> (8 * (k % 8))) as u8;
            c.copy_from_slice(&SPREAD[byte as usize].to_le_bytes());
        }
        let rest = c8.into_remainder();
        let done = w - rest.len();
        for (i, v) in rest.iter_mut().enumerate() {
            let x = done + i;
            *v = if brow[x / 64] >> (x % 64) & 1 == 1 { 255 } else { 0 };
        }
    }
}

fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let p = parent[i as usize];
        parent[i as usize] = parent[p as usize];
        i = p;
    }
    i
}

/// Joins two sets; the smaller index is the root, so a set's root is its first run.
fn union(parent: &mut [u32], a: u32, b: u32) {
    let (ra, rb) = (find(parent, a), find(parent, b));
    if ra != rb {
        let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
        parent[hi as usize] = lo;
    }
}

/// Erosion (`MIN = true`, AND) or dilation (OR) of packed `src` into `dst`.
///
/// The image is treated as one long bit string: every row ends in at least `max |offset|`
/// padding bits, so a horizontal shift never carries a real pixel into another row; setting the
/// padding to the neutral value first makes out-of-image pixels neutral (OpenCV's default
/// border). Each pass is a single loop over all words (no per-pixel work, vectorisable): one
/// horizontal AND/OR of shifted words per distinct kernel span, then a vertical AND/OR of whole
/// row ranges per kernel row. `pad` marks the padding bits of a row; they are 0 on return.
fn morph<const MIN: bool>(
    src: &mut [u64],
    dst: &mut [u64],
    (stride, h): (usize, usize),
    k: &Kernel,
    hbuf: &mut [Vec<u64>],
    pad: &[u64],
) {
    let fill = if MIN { !0u64 } else { 0 };
    let op = |a: u64, b: u64| if MIN { a & b } else { a | b };
    let n = stride * h;
    if MIN {
        for row in src.chunks_exact_mut(stride) {
            for (v, &p) in row.iter_mut().zip(pad) {
                *v |= p;
            }
        }
    }
    for (&(a, b), hb) in k.spans.iter().zip(hbuf.iter_mut()) {
        let hb = &mut hb[..n];
        hb.fill(fill);
        for off in a..=b {
            let o = off.unsigned_abs() as u32;
            if off == 0 {
                for (d, &s) in hb.iter_mut().zip(&src[..n]) {
                    *d = op(*d, s);
                }
            } else if off > 0 {
                // Bit x of the result = pixel x + o.
                for ((d, &s), &nx) in hb[..n - 1].iter_mut().zip(&src[..n - 1]).zip(&src[1..n]) {
                    *d = op(*d, (s >> o) | (nx << (64 - o)));
                }
                hb[n - 1] = op(hb[n - 1], (src[n - 1] >> o) | (fill << (64 - o)));
            } else {
                // Bit x of the result = pixel x − o.
                for ((d, &s), &pv) in hb[1..].iter_mut().zip(&src[1..n]).zip(&src[..n - 1]) {
                    *d = op(*d, (s << o) | (pv >> (64 - o)));
                }
                hb[0] = op(hb[0], (src[0] << o) | (fill >> (64 - o)));
            }
        }
    }
    if MIN {
        for row in src.chunks_exact_mut(stride) {
            for (v, &p) in row.iter_mut().zip(pad) {
                *v &= !p;
            }
        }
    }
    let dst = &mut dst[..n];
    dst.fill(fill);
    for (&(dy, _, _), &si) in k.rows.iter().zip(&k.row_span) {
        // Output rows y with y + dy inside the image.
        let y0 = (-dy).max(0) as usize;
        let y1 = (h as isize - dy).clamp(0, h as isize) as usize;
        if y0 >= y1 {
            continue;
        }
        let s0 = (y0 as isize + dy) as usize * stride;
        let len = (y1 - y0) * stride;
        for (d, &s) in dst[y0 * stride..y0 * stride + len].iter_mut().zip(&hbuf[si][s0..s0 + len]) {
            *d = op(*d, s);
        }
    }
    for row in dst.chunks_exact_mut(stride) {
        for (v, &p) in row.iter_mut().zip(pad) {
            *v &= !p;
        }
    }
}

#[inline]
fn cross(o: (i64, i64), a: (i64, i64), b: (i64, i64)) -> i64 {
    (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
}

/// Andrew's monotone chain on points sorted by (y, x); the result has no collinear points and
/// is counter-clockwise in the y-up sense (positive shoelace area).
fn convex_hull_sorted(pts: &[(i64, i64)], hull: &mut Vec<(i64, i64)>) {
    hull.clear();
    if pts.len() < 3 {
        hull.extend_from_slice(pts);
        return;
    }
    // With (y, x) order the chains come out mirrored (hence `>= 0`); the orientation is fixed
    // below. `lower` keeps the second pass from popping into the first chain.
    for &p in pts {
        while hull.len() >= 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) >= 0 {
            hull.pop();
        }
        hull.push(p);
    }
    let lower = hull.len() + 1;
    for &p in pts.iter().rev().skip(1) {
        while hull.len() >= lower && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) >= 0 {
            hull.pop();
        }
        hull.push(p);
    }
    hull.pop(); // the first point closes the loop
    let area2: i64 = (0..hull.len()).map(|i| {
        let (a, b) = (hull[i], hull[(i + 1) % hull.len()]);
        a.0 * b.1 - b.0 * a.1
    }).sum();
    if area2 < 0 {
        hull.reverse();
    }
}

/// Minimum-area enclosing rectangle of a convex polygon (counter-clockwise y-up, no collinear
/// points) by rotating calipers: one side is flush with a hull edge; the three other extreme
/// points advance monotonically as the edge turns. Exact integer comparisons per edge.
/// `angle_deg` is the direction of `width`, in [0, 90).
pub(crate) fn min_area_rect(hull: &[(i64, i64)]) -> RotatedRect {
    let n = hull.len();
    if n == 0 {
        return RotatedRect::default();
    }
    if n < 3 {
        let (a, b) = (hull[0], hull[n - 1]);
        let c = Point2::new((a.0 + b.0) as f64 / 2.0, (a.1 + b.1) as f64 / 2.0);
        let (dx, dy) = ((b.0 - a.0) as f64, (b.1 - a.1) as f64);
        return canonical(c, dx.hypot(dy), 0.0, dy.atan2(dx).to_degrees());
    }
    let dot = |p: (i64, i64), e: (i64, i64)| p.0 * e.0 + p.1 * e.1;
    let edge = |i: usize| {
        let (a, b) = (hull[i], hull[(i + 1) % n]);
        (b.0 - a.0, b.1 - a.1)
    };
    let normal = |e: (i64, i64)| (-e.1, e.0); // inward for a counter-clockwise (y-up) hull
    let e0 = edge(0);
    let argmax = |f: &dyn Fn((i64, i64)) -> i64| (0..n).max_by_key(|&j| f(hull[j])).unwrap_or(0);
    let mut right = argmax(&|p| dot(p, e0));
    let mut far = argmax(&|p| dot(p, normal(e0)));
    let mut left = argmax(&|p| -dot(p, e0));
    let mut best = (f64::INFINITY, RotatedRect::default());
    for i in 0..n {
        let e = edge(i);
        let nv = normal(e);
        let advance = |mut j: usize, f: &dyn Fn((i64, i64)) -> i64| {
            for _ in 0..n {
                let nx = (j + 1) % n;
                if f(hull[nx]) > f(hull[j]) {
                    j = nx;
                } else {
                    break;
                }
            }
            j
        };
        right = advance(right, &|p| dot(p, e));
        far = advance(far, &|p| dot(p, nv));
        left = advance(left, &|p| -dot(p, e));
        let p0 = hull[i];
        let rel = |p: (i64, i64)| (p.0 - p0.0, p.1 - p0.1);
        let (umax, umin) = (dot(rel(hull[right]), e), dot(rel(hull[left]), e));
        let vmax = dot(rel(hull[far]), nv);
        let len2 = dot(e, e) as f64;
        let area = (umax - umin) as f64 * vmax as f64 / len2;
        if area < best.0 {
            let len = len2.sqrt();
            let (ux, uy) = (e.0 as f64 / len, e.1 as f64 / len);
            let (vx, vy) = (-uy, ux);
            let (um, vm) = ((umax + umin) as f64 / 2.0 / len, vmax as f64 / 2.0 / len);
            let c = Point2::new(p0.0 as f64 + ux * um + vx * vm, p0.1 as f64 + uy * um + vy * vm);
            let wdt = (umax - umin) as f64 / len;
            let hgt = vmax as f64 / len;
            best = (area, canonical(c, wdt, hgt, uy.atan2(ux).to_degrees()));
        }
    }
    best.1
}

/// Same rectangle with its angle folded into [0, 90) (sides swapped when turned by 90°).
fn canonical(center: Point2, width: f64, height: f64, angle_deg: f64) -> RotatedRect {
    let mut a = angle_deg.rem_euclid(180.0);
    let (mut w, mut h) = (width, height);
    if a >= 90.0 {
        a -= 90.0;
        std::mem::swap(&mut w, &mut h);
    }
    RotatedRect { center, width: w, height: h, angle_deg: a }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mask(w: usize, h: usize, on: &[(usize, usize)]) -> GrayImage {
        let mut m = GrayImage::new(w, h);
        for &(x, y) in on {
            m.set(x, y, 255);
        }
        m
    }

    fn raw() -> CleanupParams {
        CleanupParams { open_size: 0, close_size: 0, shape: KernelShape::Square, min_area: 1 }
    }

    #[test]
    fn ellipse_kernels_match_opencv_shapes() {
        // getStructuringElement(MORPH_ELLIPSE, 3x3) is a cross; 5x5 drops the four corners.
        let k3 = Kernel::new(KernelShape::Ellipse, 3);
        assert_eq!(k3.rows, vec![(-1, 0, 0), (0, -1, 1), (1, 0, 0)]);
        let k5 = Kernel::new(KernelShape::Ellipse, 5);
        assert_eq!(k5.rows, vec![(-2, 0, 0), (-1, -2, 2), (0, -2, 2), (1, -2, 2), (2, 0, 0)]);
        assert_eq!(Kernel::new(KernelShape::Square, 3).spans, vec![(-1, 1)]);
    }

    #[test]
    fn single_pixel_blob_geometry() {
        let mut ex = BlobExtractor::new(raw()).unwrap();
        let blobs = ex.extract(&mask(5, 4, &[(2, 1)])).unwrap();
        assert_eq!(blobs.len(), 1);
        let b = &blobs[0];
        assert_eq!(b.area, 1);
        assert_eq!(b.centroid, Point2::new(2.5, 1.5));
        assert_eq!(b.bbox, Rect::new(2.0, 1.0, 1.0, 1.0));
        assert!((b.min_rect.width - 1.0).abs() < 1e-12 && (b.min_rect.height - 1.0).abs() < 1e-12);
        assert_eq!(b.min_rect.center, Point2::new(2.5, 1.5));
        assert_eq!(b.hull.len(), 4);
    }

    #[test]
    fn diagonal_pixels_are_one_8_connected_blob_with_a_thin_rotated_rect() {
        let on: Vec<_> = (0..10).map(|i| (i, i)).collect();
        let mut ex = BlobExtractor::new(raw()).unwrap();
        let blobs = ex.extract(&mask(12, 12, &on)).unwrap();
        assert_eq!(blobs.len(), 1);
        let r = blobs[0].min_rect;
        // The corner hull of a 10-pixel staircase is a hexagon whose minimum rectangle lies at 45°
        // with sides 10√2 (corner to corner) and √2 (across the staircase).
        assert!((r.long_side() - 10.0 * 2f64.sqrt()).abs() < 1e-9, "{r:?}");
        assert!((r.short_side() - 2f64.sqrt()).abs() < 1e-9, "{r:?}");
        assert!((r.angle_deg - 45.0).abs() < 1e-9, "{r:?}");
    }

    #[test]
    fn area_filter_erases_small_blobs_and_order_is_raster() {
        let mut on = vec![(0, 3)];
        for y in 0..3 {
            for x in 5..8 {
                on.push((x, y));
            }
        }
        let mut p = raw();
        p.min_area = 2;
        let mut ex = BlobExtractor::new(p).unwrap();
        let blobs = ex.extract(&mask(10, 5, &on)).unwrap();
        assert_eq!(blobs.len(), 1);
        assert_eq!(blobs[0].area, 9);
        assert_eq!(ex.component_count(), 2);
        assert_eq!(ex.cleaned_mask().get(0, 3), 0, "small blob erased");
        assert_eq!(ex.cleaned_mask().get(6, 1), 255);
        // Without the filter: raster order of the first pixel (row 0 before row 3).
        let mut ex = BlobExtractor::new(raw()).unwrap();
        let blobs = ex.extract(&mask(10, 5, &on)).unwrap();
        assert_eq!(blobs.iter().map(|b| b.area).collect::<Vec<_>>(), vec![9, 1]);
    }

    #[test]
    fn opening_removes_specks_and_closing_fills_holes() {
        let mut on = vec![(1, 1)]; // a speck
        for y in 4..10 {
            for x in 4..12 {
                if (x, y) != (7, 6) {
                    on.push((x, y)); // a block with a pin hole
                }
            }
        }
        let p = CleanupParams { min_area: 1, ..CleanupParams::default() };
        let mut ex = BlobExtractor::new(p).unwrap();
        let blobs = ex.extract(&mask(16, 14, &on)).unwrap();
        assert_eq!(blobs.len(), 1);
        assert_eq!(blobs[0].area, 48);
        assert_eq!(ex.cleaned_mask().get(7, 6), 255);
    }

    #[test]
    fn hull_is_counter_clockwise_on_screen_and_calipers_match_brute_force() {
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 33) as i64
        };
        for _ in 0..200 {
            let mut pts: Vec<(i64, i64)> = (0..20).map(|_| (rnd() % 50, rnd() % 50)).collect();
            pts.sort_by_key(|&(x, y)| (y, x));
            pts.dedup();
            let mut hull = Vec::new();
            convex_hull_sorted(&pts, &mut hull);
            if hull.len() < 3 {
                continue;
            }
            for i in 0..hull.len() {
                let (a, b) = (hull[i], hull[(i + 1) % hull.len()]);
                for &p in &pts {
                    assert!(cross(a, b, p) >= 0, "point outside hull");
                }
            }
            let r = min_area_rect(&hull);
            // Brute force: every edge, every point.
            let mut best = f64::INFINITY;
            for i in 0..hull.len() {
                let (a, b) = (hull[i], hull[(i + 1) % hull.len()]);
                let (ex, ey) = ((b.0 - a.0) as f64, (b.1 - a.1) as f64);
                let l = ex.hypot(ey);
                let (ux, uy) = (ex / l, ey / l);
                let (mut u0, mut u1, mut v1) = (f64::MAX, f64::MIN, f64::MIN);
                for &p in &hull {
                    let (px, py) = (p.0 as f64, p.1 as f64);
                    u0 = u0.min(px * ux + py * uy);
                    u1 = u1.max(px * ux + py * uy);
                    v1 = v1.max(((px - a.0 as f64) * -uy + (py - a.1 as f64) * ux).abs());
                }
                best = best.min((u1 - u0) * v1);
            }
            assert!((r.width * r.height - best).abs() < 1e-6 * best.max(1.0), "{} vs {best}", r.width * r.height);
        }
        // Blob hull orientation: counter-clockwise on screen = negative shoelace with y down.
        let mut ex = BlobExtractor::new(raw()).unwrap();
        let blobs = ex.extract(&mask(6, 6, &[(1, 1), (2, 1), (2, 2), (3, 3)])).unwrap();
        let hl = &blobs[0].hull;
        let s: f64 = (0..hl.len()).map(|i| {
            let (a, b) = (hl[i], hl[(i + 1) % hl.len()]);
            a.x * b.y - b.x * a.y
        }).sum();
        assert!(s < 0.0, "{hl:?}");
    }

    #[test]
    fn bad_buffer_and_params_are_errors() {
        let mut ex = BlobExtractor::new(CleanupParams::default()).unwrap();
        let bad = GrayImage { width: 4, height: 4, data: vec![0; 3] };
        assert_eq!(ex.extract(&bad).unwrap_err().to_string(), "mask buffer holds 3 bytes, but 4x4 needs 16");
        let p = CleanupParams { open_size: 99, ..CleanupParams::default() };
        assert!(matches!(BlobExtractor::new(p), Err(BlobError::InvalidParam { field: "open_size", .. })));
    }
}
