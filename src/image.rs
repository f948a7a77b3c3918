//! Owned 8-bit image buffers: the frame type every loop passes around.
//!
//! Plain `Vec<u8>` buffers (not OpenCV `Mat`s) so the hot loops are plain Rust, frames can cross
//! threads freely, and OpenCV is touched only at the I/O edges ([`crate::video`]) and where an
//! OpenCV algorithm is the reference (MOG2, HOG).

/// 8-bit single-channel image, row-major, no padding.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GrayImage {
    pub width: usize,
    pub height: usize,
    pub data: Vec<u8>,
}

impl GrayImage {
    /// A black image.
    pub fn new(width: usize, height: usize) -> Self {
        Self { width, height, data: vec![0; width * height] }
    }
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> u8 {
        self.data[y * self.width + x]
    }
    #[inline]
    pub fn set(&mut self, x: usize, y: usize, v: u8) {
        self.data[y * self.width + x] = v;
    }
}

/// 8-bit 3-channel image in OpenCV's B, G, R order, row-major, no padding.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BgrImage {
    pub width: usize,
    pub height: usize,
    pub data: Vec<u8>,
}

impl BgrImage {
    /// A black image.
    pub fn new(width: usize, height: usize) -> Self {
        Self { width, height, data: vec![0; width * height * 3] }
    }
    #[inline]
    pub fn get(&self, x: usize, y: usize) -> [u8; 3] {
        let i = (y * self.width + x) * 3;
        [self.data[i], self.data[i + 1], self.data[i + 2]]
    }
    #[inline]
    pub fn set(&mut self, x: usize, y: usize, bgr: [u8; 3]) {
        let i = (y * self.width + x) * 3;
        self.data[i..i + 3].copy_from_slice(&bgr);
    }
    /// Greyscale with OpenCV's `COLOR_BGR2GRAY` weights and rounding
    /// (Y = 0.299 R + 0.587 G + 0.114 B in 14-bit fixed point), so masks match OpenCV-based tools.
    pub fn to_gray(&self) -> GrayImage {
        let mut out = GrayImage::new(self.width, self.height);
        self.to_gray_into(&mut out);
        out
    }
    /// As [`BgrImage::to_gray`], into an existing buffer (resized if needed).
    pub fn to_gray_into(&self, out: &mut GrayImage) {
        out.width = self.width;
        out.height = self.height;
        out.data.resize(self.width * self.height, 0);
        for (o, px) in out.data.iter_mut().zip(self.data.chunks_exact(3)) {
            *o = gray_of(px);
        }
    }
    /// As [`BgrImage::to_gray_into`] for the rectangle x0..x1 × y0..y1 only (clipped to the
    /// image): a crop needs its own pixels in grey, not the whole frame's.
    pub fn to_gray_region_into(&self, x0: usize, y0: usize, x1: usize, y1: usize, out: &mut GrayImage) {
        let (x1, y1) = (x1.min(self.width), y1.min(self.height));
        let (w, h) = (x1.saturating_sub(x0), y1.saturating_sub(y0));
        out.width = w;
        out.height = h;
        out.data.resize(w * h, 0);
        if w == 0 {
            return;
        }
        for (y, row) in (y0..y1).zip(out.data.chunks_exact_mut(w)) {
            let src = &self.data[(y * self.width + x0) * 3..(y * self.width + x1) * 3];
            for (o, px) in row.iter_mut().zip(src.chunks_exact(3)) {
                *o = gray_of(px);
            }
        }
    }
}

/// One BGR pixel's grey value (OpenCV's weights, 14-bit fixed point, rounded).
#[inline]
pub(crate) fn gray_of(px: &[u8]) -> u8 {
    const SHIFT: u32 = 14;
    const BW: u32 = 1868; // round(0.114 * 2^14)
    const GW: u32 = 9617; // round(0.587 * 2^14)
    const RW: u32 = 4899; // round(0.299 * 2^14)
    let v = px[0] as u32 * BW + px[1] as u32 * GW + px[2] as u32 * RW;
    ((v + (1 << (SHIFT - 1))) >> SHIFT) as u8
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gray_of_pure_colours() {
        let mut im = BgrImage::new(3, 1);
        im.set(0, 0, [255, 0, 0]);
        im.set(1, 0, [0, 255, 0]);
        im.set(2, 0, [0, 0, 255]);
        let g = im.to_gray();
        assert_eq!(g.data, vec![29, 150, 76]);
    }
}
