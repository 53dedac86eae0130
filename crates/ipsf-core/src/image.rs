//! In-memory images and kernels.

use ndarray::Array2;

/// One channel of an image: linear intensities, nominally in `[0, 1]`, `[y][x]`.
pub type Plane = Array2<f32>;

/// A pixel-integrated PSF: odd `N x N`, centre element `(N/2, N/2)`, sums to 1.
pub type Kernel = Array2<f64>;

/// A grey (one plane) or colour (three planes, R, G, B) image.
///
/// All planes have the same shape. Colour is processed per channel.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    planes: Vec<Plane>,
}

impl Image {
    /// Clips every value to the intensity range `[0, 1]` and returns how many
    /// values were outside it (NaN counts as outside and becomes 0).
    pub fn clip_to_unit(&mut self) -> u64 {
        let mut clipped = 0u64;
        for p in &mut self.planes {
            p.mapv_inplace(|v| {
                if (0.0..=1.0).contains(&v) {
                    v
                } else {
                    clipped += 1;
                    if v > 1.0 { 1.0 } else { 0.0 }
                }
            });
        }
        clipped
    }

    /// A grey image.
    pub fn gray(plane: Plane) -> Self {
        Image {
            planes: vec![plane],
        }
    }

    /// An image from its channel planes.
    ///
    /// # Panics
    /// If `planes` is empty or the planes differ in shape.
    pub fn from_planes(planes: Vec<Plane>) -> Self {
        assert!(!planes.is_empty(), "an image needs at least one plane");
        let dim = planes[0].dim();
        assert!(
            planes.iter().all(|p| p.dim() == dim),
            "all planes of an image must have one shape"
        );
        Image { planes }
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.planes[0].nrows()
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.planes[0].ncols()
    }

    /// `(height, width)`.
    pub fn dim(&self) -> (usize, usize) {
        self.planes[0].dim()
    }

    /// Number of channels (1 or 3).
    pub fn channels(&self) -> usize {
        self.planes.len()
    }

    /// The channel planes.
    pub fn planes(&self) -> &[Plane] {
        &self.planes
    }

    /// The channel planes, mutable.
    pub fn planes_mut(&mut self) -> &mut [Plane] {
        &mut self.planes
    }

    /// The channel planes, by value.
    pub fn into_planes(self) -> Vec<Plane> {
        self.planes
    }

    /// Applies `f` to every plane, returning a new image.
    pub fn map_planes(&self, f: impl FnMut(&Plane) -> Plane) -> Image {
        Image::from_planes(self.planes.iter().map(f).collect())
    }
}
