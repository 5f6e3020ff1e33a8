//! A replay [`Window`] as the Q-network's tensors.

use swarmbridge_qnet::{GraphBatch, QNetConfig, QNetError, SequenceBatch};

use crate::replay::Window;

/// The tensors of a window batch for a network of `config`.
pub fn to_sequence_batch(
    config: &QNetConfig,
    w: &Window,
    burn_in: usize,
    train_steps: usize,
) -> Result<SequenceBatch, QNetError> {
    let graphs = GraphBatch::from_slices(config, w.batch, w.time, &w.nodes, &w.edges, &w.mask)?;
    SequenceBatch::from_slices(
        graphs,
        &w.actions,
        &w.rewards,
        &w.done,
        &w.valid,
        burn_in,
        train_steps,
    )?
    .with_demonstrated(&w.demonstrated)?
    .with_returns(&w.returns)
}
