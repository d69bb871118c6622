//! Value iteration's sweep over a block of states ([`BlockSweep`]): the Gauss-Seidel Bellman
//! sweep of [`value_iteration`](super::value_iteration) restricted to a contiguous range of
//! states, for a caller that sweeps the blocks of an MDP side by side (the host's threads).

use core::cell::Cell;
use core::ops::Range;

use super::value_iteration::block_sweep;
use crate::error::{Error, Field, check_len};
use crate::mdp::{Mdp, Reward};

/// Value iteration's Bellman sweep over the states `start..end` of an MDP, checked once.
///
/// [`sweep`](Self::sweep) updates those states in place, `V(x) <- max_a r(x,a) + gamma sum_y
/// P_a(x,y) V(y)`, reading every state's value from the caller's cells: the states of the
/// block already updated in this sweep, the others as the caller holds them. The block's
/// states go in the sweep's even/odd order of their offsets from `start` (the even offsets,
/// then the odd ones: the even and the odd states when `start` is even). It is the code of
/// [`value_iteration`](super::value_iteration)'s sweep, for every layout of the transitions,
/// so the block `0..S` is one of its sweeps, to the bit.
#[derive(Clone, Copy, Debug)]
pub struct BlockSweep<'m> {
    mdp: Mdp<'m>,
    reward: Reward<'m>,
    start: usize,
    end: usize,
}

impl<'m> BlockSweep<'m> {
    /// The sweep of `states` (within `0..S`, possibly empty) for `reward`. Errors: the reward's
    /// length ([`Error::Shape`] with [`Field::Reward`]), a range that ends past `S` or starts
    /// after its end ([`Error::Index`] with [`Field::States`]: `at` 1 and the end for the
    /// former, `at` 0 and the start for the latter).
    pub fn new_checked(
        mdp: &Mdp<'m>,
        reward: Reward<'m>,
        states: Range<usize>,
    ) -> Result<Self, Error> {
        let (s, a) = (mdp.num_states(), mdp.num_actions());
        check_len(Field::Reward, reward.values(), reward.kind().len(s, a))?;
        if states.end > s {
            return Err(Error::Index {
                field: Field::States,
                at: 1,
                value: states.end,
                limit: s + 1,
            });
        }
        if states.start > states.end {
            return Err(Error::Index {
                field: Field::States,
                at: 0,
                value: states.start,
                limit: states.end + 1,
            });
        }
        Ok(BlockSweep {
            mdp: *mdp,
            reward,
            start: states.start,
            end: states.end,
        })
    }

    /// The block's states.
    pub fn states(&self) -> Range<usize> {
        self.start..self.end
    }

    /// One sweep of the block over `values` (one cell per state of the MDP, finite); returns
    /// the largest `|change|` of the block's states (0 for an empty block). Errors:
    /// [`Error::Shape`] with [`Field::Values`] when `values` has not `S` cells.
    pub fn sweep(&self, values: &[Cell<f32>]) -> Result<f32, Error> {
        check_len(Field::Values, values, self.mdp.num_states())?;
        let states = self.start..self.end;
        Ok(block_sweep(&self.mdp, &self.reward, values, states))
    }
}
