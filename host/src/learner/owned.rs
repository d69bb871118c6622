//! The learner's owned memory and the core's [`ActiveLearner`] that borrows it, held
//! together on the heap.

use active_irl_core::active::{ActiveLearner, DemoStore};
use active_irl_core::query::Strategy;
use active_irl_core::{Pair, TabularLikelihood, WorkspaceMut};
use ouroboros::self_referencing;

use super::error::{CoreContext, LearnerError};
use super::settings::LoopSettings;
use crate::criteria::CriterionScratch;
use crate::io::MdpFile;
use crate::memory::{DEMO_CAPACITY, LearnerMemory};
use crate::model::{FileModel, ModelInputs};
use crate::parallel::Threads;
use crate::priors::{HostPrior, PriorStorage};

/// The core's learner over an MDP file's model, the host's prior and a run-time criterion.
pub(super) type CoreLearner<'a> = ActiveLearner<
    'a,
    TabularLikelihood<'a, FileModel<'a>>,
    HostPrior<'a>,
    Strategy<'a>,
    WorkspaceMut<'a>,
>;

/// The MDP file, the prior's storage, the buffers, the demonstration and the criterion's
/// scratch, each boxed, and the core learner that borrows them.
#[self_referencing]
pub(super) struct OwnedLearner {
    pub(super) file: MdpFile,
    storage: PriorStorage,
    memory: LearnerMemory,
    demo: DemoStore<DEMO_CAPACITY>,
    selection: Selection,
    #[borrows(file)]
    #[covariant]
    inputs: ModelInputs<'this>,
    #[borrows(file, inputs, storage, mut memory, mut demo, mut selection)]
    #[covariant]
    pub(super) learner: CoreLearner<'this>,
}

/// What the criterion borrows: its scratch, the states it must not ask and the trajectory
/// scores' work (`2 S` numbers for trajectory queries, else empty); and the threads the
/// likelihood's solves past 65,535 states borrow.
pub(super) struct Selection {
    scratch: CriterionScratch,
    excluded: Vec<bool>,
    trajectory: Vec<f32>,
    threads: Threads,
}

/// What [`build`] owns and how it starts.
pub(super) struct Parts<'s> {
    pub file: MdpFile,
    pub storage: PriorStorage,
    pub memory: LearnerMemory,
    pub scratch: CriterionScratch,
    pub demo: &'s [Pair],
    pub settings: &'s LoopSettings,
    pub model: crate::model::ModelChoice,
    pub start: &'s [f32],
}

/// Moves `parts` to the heap and builds the core learner over them (every buffer checked by
/// the core).
pub(super) fn build(parts: Parts<'_>) -> Result<OwnedLearner, LearnerError> {
    let Parts {
        file,
        storage,
        memory,
        scratch,
        demo,
        settings,
        model,
        start,
    } = parts;
    let trajectory = if settings.horizon > 1 {
        vec![0.0; 2 * file.num_states()]
    } else {
        Vec::new()
    };
    let mut store = DemoStore::<DEMO_CAPACITY>::new();
    for pair in demo {
        let _ = store.push(*pair);
    }
    OwnedLearnerTryBuilder {
        file,
        storage,
        memory,
        demo: store,
        selection: Selection {
            scratch,
            excluded: settings.excluded.clone(),
            trajectory,
            threads: Threads(settings.threads),
        },
        inputs_builder: |file| ModelInputs::new(file, model).map_err(LearnerError::from),
        learner_builder: |file, inputs, storage, memory, demo, selection| {
            let Selection {
                scratch,
                excluded,
                trajectory,
                threads,
            } = selection;
            let threads: &Threads = threads;
            let mdp = file.mdp().core("mdp")?;
            let model = inputs.model()?;
            let prior = storage.prior()?;
            let strategy = scratch.strategy(settings.strategy, settings.alpha)?;
            let buffers = memory.buffers(start, demo.as_mut_view()).core("buffers")?;
            let likelihood = TabularLikelihood::new_checked(mdp, model, settings.eta)
                .core("learner")?
                .with_values_solver(threads);
            let mut learner = ActiveLearner::new_checked(
                likelihood,
                prior,
                strategy,
                settings.inference,
                buffers,
            )
            .core("learner")?;
            learner.exclude(excluded).core("--exclude-states")?;
            learner
                .query_trajectories(settings.horizon, trajectory)
                .core("--horizon")?;
            if (0..file.num_states()).all(|x| !learner.is_askable(x)) {
                return Err(LearnerError::Host(crate::errors::CliError::input(
                    "--exclude-states: every state is left out (excluded, or every action \
                     alike), none is left to ask",
                )));
            }
            Ok(learner)
        },
    }
    .try_build()
}
