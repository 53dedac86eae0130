//! The kernel field: kernels on a regular grid of cells over the frame.

use ipsf_core::{Error, Result};
use ndarray::Array2;

use crate::kernel::Kernel;

/// Kernels on a regular `rows x cols` grid of cells over a frame: cell
/// `(i, j)` covers `[i H / rows, (i+1) H / rows) x [j W / cols, (j+1) W /
/// cols)` and its kernel holds at the cell's centre
/// ([`KernelField::centre_px`]). All kernels are validated [`Kernel`]s of
/// one odd size.
#[derive(Clone, Debug, PartialEq)]
pub struct KernelField {
    pub(super) frame: (usize, usize),
    pub(super) grid: (usize, usize),
    pub(super) kernels: Vec<Kernel>,
}

impl KernelField {
    /// A field over a `frame = (height, width)` image with `grid = (rows,
    /// cols)` cells and their kernels in row-major order.
    ///
    /// # Errors
    /// [`Error::Invalid`] naming `kernel field`: an empty grid or one with
    /// more cells than pixels along an axis, a kernel count other than
    /// `rows cols`, a kernel that is not a valid [`Kernel`] (odd, square,
    /// non-negative, summing to 1) or whose size differs from cell `(0, 0)`'s,
    /// or kernels larger than the frame. The message names the grid cell.
    pub fn new(
        frame: (usize, usize),
        grid: (usize, usize),
        kernels: Vec<Array2<f64>>,
    ) -> Result<Self> {
        let bad = |m: String| Err(Error::invalid("kernel field", m));
        let (rows, cols) = grid;
        if rows == 0 || cols == 0 || rows > frame.0 || cols > frame.1 {
            return bad(format!(
                "grid of {rows} x {cols} cells does not fit a {} x {} frame",
                frame.0, frame.1
            ));
        }
        if kernels.len() != rows * cols {
            return bad(format!(
                "{rows} x {cols} grid needs {} kernels, got {}",
                rows * cols,
                kernels.len()
            ));
        }
        let mut out = Vec::with_capacity(kernels.len());
        for (n, array) in kernels.into_iter().enumerate() {
            let (i, j) = (n / cols, n % cols);
            let k = match Kernel::new(array) {
                Ok(k) => k,
                Err(e) => return bad(format!("cell (row {i}, column {j}): {e}")),
            };
            if let Some(first) = out.first().map(|k: &Kernel| k.side()) {
                if k.side() != first {
                    return bad(format!(
                        "cell (row {i}, column {j}): kernel is {s} x {s}, cell (row 0, column 0)'s is \
                         {first} x {first}; all kernels must have one size",
                        s = k.side()
                    ));
                }
            }
            if let Err(e) = k.check_fits(frame) {
                return bad(format!("cell (row {i}, column {j}): {e}"));
            }
            out.push(k);
        }
        Ok(KernelField {
            frame,
            grid,
            kernels: out,
        })
    }

    /// A field whose kernel at each cell is `kernel_at(y_px, x_px)`, the
    /// position being the cell's centre ([`KernelField::centre_px`]).
    ///
    /// # Errors
    /// The first error of `kernel_at`, or as [`KernelField::new`].
    pub fn from_fn(
        frame: (usize, usize),
        grid: (usize, usize),
        mut kernel_at: impl FnMut(f64, f64) -> Result<Array2<f64>>,
    ) -> Result<Self> {
        let mut kernels = Vec::with_capacity(grid.0 * grid.1);
        for i in 0..grid.0 {
            for j in 0..grid.1 {
                let (y, x) = centre(frame, grid, i, j);
                kernels.push(kernel_at(y, x)?);
            }
        }
        KernelField::new(frame, grid, kernels)
    }

    /// The field with `kernel` in every cell (the shift-invariant blur).
    ///
    /// # Errors
    /// As [`KernelField::new`].
    pub fn constant(frame: (usize, usize), grid: (usize, usize), kernel: &Kernel) -> Result<Self> {
        KernelField::new(frame, grid, vec![kernel.array().clone(); grid.0 * grid.1])
    }

    /// The frame `(height, width)` in pixels.
    pub fn frame(&self) -> (usize, usize) {
        self.frame
    }

    /// The grid `(rows, cols)`.
    pub fn grid(&self) -> (usize, usize) {
        self.grid
    }

    /// The kernel of cell `(row, col)`.
    ///
    /// # Panics
    /// If the cell is outside the grid.
    pub fn kernel(&self, row: usize, col: usize) -> &Kernel {
        assert!(
            row < self.grid.0 && col < self.grid.1,
            "cell outside the grid"
        );
        &self.kernels[row * self.grid.1 + col]
    }

    /// All kernels, row-major over the grid.
    pub fn kernels(&self) -> &[Kernel] {
        &self.kernels
    }

    /// The kernels' radius `N / 2` in pixels.
    pub fn radius(&self) -> usize {
        self.kernels[0].radius()
    }

    /// The centre `(y_px, x_px)` of cell `(row, col)` in pixel coordinates
    /// (pixel centres at integers): `y = (row + 1/2) H / rows - 1/2`.
    pub fn centre_px(&self, row: usize, col: usize) -> (f64, f64) {
        centre(self.frame, self.grid, row, col)
    }

    /// [`KernelField::centre_px`] of cell `(row, col)` of a `grid` over
    /// `frame`, before the field exists (to compute its kernels).
    pub fn cell_centre_px(
        frame: (usize, usize),
        grid: (usize, usize),
        row: usize,
        col: usize,
    ) -> (f64, f64) {
        centre(frame, grid, row, col)
    }

    /// Whether every cell has the same kernel.
    pub fn is_constant(&self) -> bool {
        self.kernels.iter().all(|k| k == &self.kernels[0])
    }

    /// The kernel with the largest second moment about its centre (the
    /// widest blur): its filter reach bounds the others' in practice, and
    /// sets the padding and crop margins.
    pub(super) fn widest(&self) -> &Kernel {
        let moment = |k: &Kernel| {
            let c = k.radius() as f64;
            k.array()
                .indexed_iter()
                .map(|((i, j), &v)| v * ((i as f64 - c).powi(2) + (j as f64 - c).powi(2)))
                .sum::<f64>()
        };
        self.kernels
            .iter()
            .max_by(|a, b| moment(a).total_cmp(&moment(b)))
            .expect("a field has at least one kernel")
    }
}

pub(super) fn centre(
    frame: (usize, usize),
    grid: (usize, usize),
    i: usize,
    j: usize,
) -> (f64, f64) {
    let c = |k: usize, n: usize, g: usize| (k as f64 + 0.5) * n as f64 / g as f64 - 0.5;
    (c(i, frame.0, grid.0), c(j, frame.1, grid.1))
}
