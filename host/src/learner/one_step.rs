//! One posterior step over a demonstration, without a loop: the `posterior` and `query`
//! commands' estimate ([`crate::estimation`]) with its seeded generator and the learner's
//! errors.

use active_irl_core::Pair;
use rand_core::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

use super::LearnerError;
use crate::estimation::{self, PosteriorResult, PosteriorSettings, QueryRequest, QueryResult};
use crate::io::MdpFile;

/// The posterior of `file`'s reward given `pairs` ([`estimation::estimate_posterior`]),
/// every random draw from a generator seeded with `seed`.
pub fn estimate_posterior(
    file: &MdpFile,
    pairs: &[Pair],
    settings: &PosteriorSettings,
    seed: u64,
) -> Result<PosteriorResult, LearnerError> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    Ok(estimation::estimate_posterior(
        file, pairs, settings, &mut rng, None,
    )?)
}

/// The posterior, then `request`'s criterion on it ([`estimation::estimate_and_query`]),
/// every random draw from a generator seeded with `seed`.
pub fn estimate_and_query(
    file: &MdpFile,
    pairs: &[Pair],
    settings: &PosteriorSettings,
    seed: u64,
    request: QueryRequest<'_>,
) -> Result<(PosteriorResult, QueryResult), LearnerError> {
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(seed);
    Ok(estimation::estimate_and_query(
        file, pairs, settings, &mut rng, request,
    )?)
}
