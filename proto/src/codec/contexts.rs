//! Context selection of `CODEC_ID_QUANT_PREDICT_HUFFMAN`: which Huffman table codes each symbol.
//!
//! Conditional coding of correlated components (the context modelling of JPEG-LS, Weinberger, Seroussi and
//! Sapiro, IEEE TIP 2000, here with static per-frame tables): a residual's table is chosen by the bit lengths
//! of residuals already coded, of this point (a range jump moves x, y and z together) and of the previous point
//! on the same axis (a noisy stretch stays noisy). Intensity is chosen by the bands of the two previous levels.
//! Encoder and decoder share this one state machine, so they cannot disagree.

use super::predict::CONTEXTS;

/// Values of a secondary (previous-point) context: the capped bit length halved.
const SECONDARY: usize = CONTEXTS.div_ceil(2);
/// x tables: by the previous point's x residual.
const X_TABLES: usize = CONTEXTS;
/// y (and z) tables: by this point's x (max of x, y) residual times the previous point's y (z) residual.
const YZ_TABLES: usize = CONTEXTS * SECONDARY;
/// All residual tables.
pub const XYZ_TABLES: usize = X_TABLES + 2 * YZ_TABLES;
/// Intensity tables: top 4 bits of the previous level times top 3 bits of the one before.
pub const INTENSITY_TABLES: usize = 16 * 8;

/// Frames with fewer valid points than this use coarse contexts ([`ContextState::new`]): their symbols would
/// spread too thinly over the fine contexts for the tables to pay for themselves.
pub const FINE_CONTEXTS_MIN_POINTS: usize = 32_768;

/// What the next symbols' tables depend on.
#[derive(Debug, Default, Clone, Copy)]
pub struct ContextState {
    /// `usize::MAX` with fine contexts, 0 with coarse ones (drops the secondary contexts and the level before
    /// last without a branch).
    fine: usize,
    x: usize,
    /// Secondary contexts of the next y and z residuals, already halved and masked.
    y: usize,
    z: usize,
    level1: u8,
    level2: u8,
}

impl ContextState {
    /// The initial state; `coarse` drops the secondary contexts.
    pub fn new(coarse: bool) -> Self {
        Self {
            fine: if coarse { 0 } else { usize::MAX },
            ..Self::default()
        }
    }

    /// Table of the next point's x residual.
    #[inline(always)]
    pub fn x_table(&self) -> usize {
        self.x
    }

    /// Table of the y residual after an x residual of context `cx = context_of(vx)`.
    #[inline(always)]
    pub fn y_table_of(&self, cx: usize) -> usize {
        X_TABLES + cx * SECONDARY + self.y
    }

    /// Table of the z residual after `vx`, `vy`, from `cxy = context_of(max(vx, vy))` (the larger of their two
    /// contexts).
    #[inline(always)]
    pub fn z_table_of(&self, cxy: usize) -> usize {
        X_TABLES + YZ_TABLES + cxy * SECONDARY + self.z
    }

    /// Table of the next intensity level, numbered after the residual tables.
    #[inline(always)]
    pub fn intensity_table(&self) -> usize {
        XYZ_TABLES + self.intensity_index()
    }

    /// [`Self::intensity_table`] counted from the first intensity table.
    #[inline(always)]
    pub fn intensity_index(&self) -> usize {
        let before_last = usize::from(self.level2 >> 5) & self.fine;
        usize::from(self.level1 >> 4) * 8 + before_last
    }

    /// Advances past a point whose residuals have contexts `c` (`context_of` of each).
    #[inline(always)]
    pub fn after_contexts(&mut self, c: [usize; 3]) {
        self.x = c[0];
        self.y = (c[1] / 2) & self.fine;
        self.z = (c[2] / 2) & self.fine;
    }

    /// Advances past an intensity level.
    #[inline(always)]
    pub fn after_level(&mut self, level: u8) {
        self.level2 = self.level1;
        self.level1 = level;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::codec::predict::context_of;

    #[test]
    fn tables_are_in_range_and_disjoint_by_family() {
        let mut state = ContextState::new(false);
        state.after_contexts([context_of(u64::MAX); 3]);
        state.after_level(255);
        state.after_level(255);
        assert!(state.x_table() < X_TABLES);
        let top = context_of(u64::MAX);
        assert!((X_TABLES..X_TABLES + YZ_TABLES).contains(&state.y_table_of(top)));
        assert!((X_TABLES + YZ_TABLES..XYZ_TABLES).contains(&state.z_table_of(top)));
        assert_eq!(state.intensity_table(), XYZ_TABLES + INTENSITY_TABLES - 1);
    }
}
