//! [`Mdp.from_gymnasium`](crate::mdp::Mdp): a toy-text environment's table
//! `env.unwrapped.P[s][a] = [(p, next, reward, terminated), ...]` (FrozenLake, Taxi,
//! CliffWalking) as an MDP: the state-action reward is the expected reward of the
//! transitions, and every state that a transition ends the episode in is absorbing (each
//! action stays there with reward 0), as an episode's end is in a discounted MDP.

use active_irl::io::{CsrArrays, RewardData, TransitionRows};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::errors::input_error;

/// One entry of the table: probability, next state, reward, whether the episode ends.
type Outcome = (f64, i64, f64, bool);

/// The environment's table, read whole: `S`, `A` and each state-action's outcomes.
pub struct Table {
    pub num_states: usize,
    pub num_actions: usize,
    outcomes: Vec<Vec<Outcome>>,
}

/// Reads `env.unwrapped.P` with `S = env.observation_space.n`, `A = env.action_space.n`.
pub fn read_table(env: &Bound<'_, PyAny>) -> PyResult<Table> {
    let discrete = |space: &str| -> PyResult<usize> {
        env.getattr(space)?.getattr("n")?.extract().map_err(|_| {
            PyValueError::new_err(format!("env.{space}: not a Discrete space with n states"))
        })
    };
    let (s, a) = (discrete("observation_space")?, discrete("action_space")?);
    let table = env.getattr("unwrapped")?.getattr("P").map_err(|_| {
        PyValueError::new_err("env.unwrapped.P: the environment has no transition table")
    })?;
    let mut outcomes = Vec::with_capacity(s.saturating_mul(a).min(1 << 24));
    for x in 0..s {
        let row = table.get_item(x)?;
        for action in 0..a {
            let list = row.get_item(action)?;
            outcomes.push(list.extract::<Vec<Outcome>>().map_err(|_| {
                PyValueError::new_err(format!(
                    "env.unwrapped.P[{x}][{action}]: expected a list of (p, next, reward, terminated)"
                ))
            })?);
        }
    }
    Ok(Table {
        num_states: s,
        num_actions: a,
        outcomes,
    })
}

impl Table {
    /// The states some transition ends the episode in.
    fn terminal_states(&self) -> Vec<bool> {
        let mut terminal = vec![false; self.num_states];
        for &(_, y, _, done) in self.outcomes.iter().flatten() {
            if let Some(t) = usize::try_from(y).ok().and_then(|y| terminal.get_mut(y))
                && done
            {
                *t = true;
            }
        }
        terminal
    }

    /// The CSR arrays (each row checked as the file reader does) and the expected reward.
    pub fn into_parts(self) -> PyResult<(CsrArrays, RewardData)> {
        let terminal = self.terminal_states();
        let (s, a) = (self.num_states, self.num_actions);
        let mut rows = TransitionRows::new("env", s, a).map_err(input_error)?;
        let mut reward = vec![0.0f32; s * a];
        for (i, outcomes) in self.outcomes.iter().enumerate() {
            let (x, action) = (i / a, i % a);
            let field = format!("unwrapped.P[{x}][{action}]");
            if terminal[x] {
                rows.push_row(&field, &[(x as i64, 1.0)])
                    .map_err(input_error)?;
                continue;
            }
            let pairs: Vec<(i64, f64)> = outcomes.iter().map(|o| (o.1, o.0)).collect();
            rows.push_row(&field, &pairs).map_err(input_error)?;
            reward[i] = outcomes.iter().map(|o| o.0 * o.2).sum::<f64>() as f32;
        }
        Ok((rows.finish(), RewardData::StateAction(reward)))
    }
}
