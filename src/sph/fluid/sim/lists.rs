//! The neighbour structures of a fluid scene: the cell grid, the half lists the pair-once loops
//! sweep, and the full lists only what the half lists do not cover needs.

use crate::sph::fluid::pairs::PairCache;
use crate::sph::half_list::HalfList;
use crate::sph::neighbours::{Axes, CellGrid, NeighbourList};

/// What the pair loops read of the neighbourhoods, rebuilt together.
///
/// When the half lists hold (`half_ok`), `nl` holds the walls' lists (their fluid neighbours,
/// which the wall extrapolation and the seed walls' continuity read) and the fluid's own lists
/// are empty: the half lists hold the fluid's neighbours, and the fluid's full lists are never
/// stored. Otherwise `nl` holds every list and the gather loops read it.
#[derive(Debug, Default)]
pub(crate) struct Lists<const D: usize> {
    pub grid: CellGrid<D>,
    pub nl: NeighbourList,
    pub half: HalfList,
    pub half_ok: bool,
    /// What the symplectic drift's continuity sweep reads of the last momentum sweep's pairs
    /// (laid out as `half`'s entries, so a build invalidates it).
    pub pairs: PairCache<D>,
    /// Never fill `pairs` (the continuity sweep then finds its pairs itself): for A/B
    /// measurements and the test that the two agree.
    pub pairs_off: bool,
}

impl<const D: usize> Lists<D> {
    /// Bins `pos` (fluid `0..nf`, then walls) with reach `reach` (m) on periodic axes `axes`
    /// and builds the lists: the fluid's half lists when `half_pairs` asks for them and the
    /// particles are in cell order, and the full lists of every particle they do not cover.
    pub fn build(
        &mut self,
        pos: [&[f64]; D],
        reach: f64,
        axes: Axes<D>,
        nf: usize,
        half_pairs: bool,
    ) {
        self.grid.bin_in(pos, reach, axes, nf);
        self.build_binned(pos, nf, half_pairs);
    }

    /// [`Lists::build`] on the grid's last binning, which must be of `pos` (fluid `0..nf`,
    /// then walls) as they are now: what `build` does after binning.
    pub fn build_binned(&mut self, pos: [&[f64]; D], nf: usize, half_pairs: bool) {
        self.pairs.valid = false;
        self.half_ok = half_pairs && self.half.build_from_grid(&self.grid, pos, nf);
        let from = if self.half_ok { nf } else { 0 };
        self.grid.lists_from(pos, from, &mut self.nl);
    }
}
