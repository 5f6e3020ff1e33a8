//! Double DQN with n-step returns over replayed sequences, R2D2-style.

use tch::{Kind, Reduction, Tensor};

use crate::ACTIONS;
use crate::error::QNetError;
use crate::graph::GraphBatch;
use crate::init::{FLOAT_CPU, dim};
use crate::mixer::{Mixer, joint_state};
use crate::net::QNet;

/// Sequences sampled from replay, each window `burn_in + train_steps + n_step` steps long: the
/// burn-in rebuilds the LSTM state the stored policy had, the train steps get a loss, and the
/// last `n_step` steps only provide their bootstrap targets.
#[derive(Debug)]
pub struct SequenceBatch {
    /// The observations, `[B, T, …]`.
    pub graphs: GraphBatch,
    /// Action taken at each step, `[B, T]` i64 in `0..ACTIONS` (padding steps too).
    pub actions: Tensor,
    /// Reward received after acting at each step, `[B, T]` f32.
    pub rewards: Tensor,
    /// 1 at a terminal step (an episode that ended, not one cut by its time limit), `[B, T]` f32.
    pub done: Tensor,
    /// 0 on padding past the episode's end, `[B, T]` f32.
    pub valid: Tensor,
    /// 1 where the action was a demonstrator's, `[B, T]` f32 (all 0 unless
    /// [`with_demonstrated`](Self::with_demonstrated) set it).
    pub demonstrated: Tensor,
    /// The discounted return from each step to its episode's end under the policy that acted,
    /// `[B, T]` f32 (all 0 unless [`with_returns`](Self::with_returns) set them).
    pub returns: Tensor,
    /// Steps that only warm the LSTM.
    pub burn_in: usize,
    /// Steps that get a loss.
    pub train_steps: usize,
}

impl SequenceBatch {
    /// A batch from flat `[B × T]` arrays, b-major, as the learner's replay keeps them.
    pub fn from_slices(
        graphs: GraphBatch,
        actions: &[i64],
        rewards: &[f32],
        done: &[bool],
        valid: &[bool],
        burn_in: usize,
        train_steps: usize,
    ) -> Result<Self, QNetError> {
        let steps = graphs.batch * graphs.time;
        for (what, len) in [
            ("actions", actions.len()),
            ("rewards", rewards.len()),
            ("done", done.len()),
            ("valid", valid.len()),
        ] {
            if len != steps {
                return Err(QNetError::shape(what, steps, len));
            }
        }
        let shape = [dim(graphs.batch), dim(graphs.time)];
        let flags = |v: &[bool]| Tensor::from_slice(v).view(shape).to_kind(Kind::Float);
        Ok(Self {
            actions: Tensor::from_slice(actions).view(shape),
            rewards: Tensor::from_slice(rewards).view(shape),
            done: flags(done),
            valid: flags(valid),
            demonstrated: Tensor::zeros(shape, FLOAT_CPU),
            returns: Tensor::zeros(shape, FLOAT_CPU),
            graphs,
            burn_in,
            train_steps,
        })
    }

    /// Marks the steps whose action was a demonstrator's (`[B × T]`, b-major), for the
    /// large-margin loss.
    pub fn with_demonstrated(mut self, demonstrated: &[bool]) -> Result<Self, QNetError> {
        let steps = self.graphs.batch * self.graphs.time;
        if demonstrated.len() != steps {
            return Err(QNetError::shape("demonstrated", steps, demonstrated.len()));
        }
        self.demonstrated = Tensor::from_slice(demonstrated)
            .view([dim(self.graphs.batch), dim(self.graphs.time)])
            .to_kind(Kind::Float);
        Ok(self)
    }

    /// Sets each step's discounted return to its episode's end (`[B × T]`, b-major), for the
    /// self-imitation loss.
    pub fn with_returns(mut self, returns: &[f32]) -> Result<Self, QNetError> {
        let steps = self.graphs.batch * self.graphs.time;
        if returns.len() != steps {
            return Err(QNetError::shape("returns", steps, returns.len()));
        }
        self.returns =
            Tensor::from_slice(returns).view([dim(self.graphs.batch), dim(self.graphs.time)]);
        Ok(self)
    }
}

/// The loss's hyperparameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DqnParams {
    /// Discount per step, in `[0, 1]`.
    pub gamma: f64,
    /// Steps of real reward before bootstrapping, at least 1.
    pub n_step: usize,
    /// Where the Huber loss turns from quadratic to linear.
    pub huber_delta: f64,
    /// Consecutive windows that are one sample of `group` agents over the same steps, whose
    /// values are mixed: the loss fits the mean of their Q-values to the mean of their targets
    /// (value decomposition, VDN, scaled by `1/group` to keep the loss's scale). 1: every window
    /// alone (independent Q-learning).
    pub group: usize,
    /// Weight of the loss where the target is below the Q-value, in `(0, 1]` (1: the plain
    /// loss; less: hysteretic learners, which lower values more slowly than they raise them).
    pub negative_td_weight: f64,
    /// Weight λ of the large-margin loss on the demonstrated steps (0: none).
    pub large_margin_weight: f64,
    /// The margin by which that loss ranks a demonstrated action above every other.
    pub large_margin: f64,
    /// Weight of the self-imitation loss, which raises a step's value to the return its episode
    /// actually got where that is higher (0: none).
    pub self_imitation_weight: f64,
}

impl Default for DqnParams {
    /// DESIGN §7's starting values: γ 0.99, 4-step returns, Huber δ 1.
    fn default() -> Self {
        Self {
            gamma: 0.99,
            n_step: 4,
            huber_delta: 1.0,
            group: 1,
            negative_td_weight: 1.0,
            large_margin_weight: 0.0,
            large_margin: 0.8,
            self_imitation_weight: 0.0,
        }
    }
}

/// Double DQN with n-step returns over each window.
///
/// Burn-in steps only warm the LSTM: both nets run them without gradients and continue from the
/// detached state, which is zero for a window whose last burn-in step is padding (no history:
/// the trained part starts an episode). The loss covers steps `t` in
/// `[burn_in, burn_in + train_steps)` where `valid`, with target
/// `G = Σ_{k<n} γ^k r_{t+k}` (stopping after a done) plus, if no done in `[t, t+n)`,
/// `γ^n Q_target(s_{t+n}, argmax_a Q_online(s_{t+n}, a))`. A done is a terminal state: nothing
/// follows it. A return that meets padding (`valid` 0) before any done has neither its rewards
/// nor a bootstrap, so step `t` gets no loss: that is how an episode cut by its time limit is
/// told from one that ended, since treating the cut as terminal would teach values that depend
/// on the time left, which the observation does not show (Pardo et al., "Time Limits in
/// Reinforcement Learning", 2018).
///
/// A step whose target is below its value is weighted by `negative_td_weight` (hysteretic
/// learners; the mean is still over the covered steps).
///
/// With `large_margin_weight` λ > 0, every valid trained step whose action `a_E` was
/// demonstrated adds DQfD's large-margin loss (Hester et al., 2018),
/// `λ · mean(max_a [Q(s, a) + m · (a ≠ a_E)] − Q(s, a_E))` over those steps, `m` the
/// `large_margin`: zero only once the demonstrated action leads every other by `m`. It is each
/// agent's own (never mixed), since the demonstrator chose each agent's action.
///
/// With `self_imitation_weight` λ > 0, every valid trained step adds
/// `λ · mean(huber(Q(s, a), max(R, Q(s, a))))`, `R` its discounted return to the episode's end
/// (`returns`): self-imitation learning (Oh et al., "Self-Imitation Learning", ICML 2018) in
/// the lower-bound form for Q-learning (Tang, "Self-Imitation Learning via Generalized Lower
/// Bound Q-learning", NeurIPS 2020). A return the policy once got bounds the optimal value from
/// below, so only values under it are raised, and a rare success is propagated back through
/// its whole episode at once instead of `n_step` steps per target update. It is each agent's
/// own, never mixed. It uses no knowledge of the task's solution: only the policy's own
/// episodes.
///
/// With `group` > 1 the `group` windows of a sample are the agents of one arena over the same
/// steps (so they cover the same steps), and the loss is taken between the means over the group
/// of `Q` and of `G`: since `G` is linear in the rewards and the bootstrap, that is VDN's target for
/// `Q_tot = Σ Q_i` on the summed rewards, divided by `group`. [`qmix_loss`] mixes them by a
/// network instead of the mean.
///
/// Requires `T == burn_in + train_steps + n_step` and a batch that is a multiple of `group`.
/// Returns the mean Huber loss over the covered steps (a scalar with gradients into `online`; 0
/// if none is valid) and their mean |TD error|.
pub fn double_dqn_loss(
    online: &QNet,
    target: &QNet,
    batch: &SequenceBatch,
    params: &DqnParams,
) -> Result<(Tensor, f64), QNetError> {
    loss(online, target, Mix::Mean, batch, params)
}

/// [`double_dqn_loss`] with the group's values mixed by QMIX's monotonic network instead of their
/// mean: the loss is between `Q_tot = mixer(Q_1 … Q_N; s_t)` of the actions taken and
/// `mean_i Σ_{k<n} γ^k r^i_{t+k} + γ^n target_mixer(Q^target_i(s_{t+n}, a*_i); s_{t+n})`, each
/// agent's bootstrap action `a*_i` the online net's greedy one (double DQN per agent, as in
/// QMIX), and the joint state `s` built by [`joint_state`] from the agents' own nodes. The
/// rewards' mean is the team reward where every agent is rewarded alike (DESIGN §3).
///
/// Requires `params.group` equal to the mixer's agents, and both mixers of one configuration.
pub fn qmix_loss(
    online: &QNet,
    target: &QNet,
    mixers: (&Mixer, &Mixer),
    batch: &SequenceBatch,
    params: &DqnParams,
) -> Result<(Tensor, f64), QNetError> {
    let (mixer, target_mixer) = mixers;
    if mixer.config() != target_mixer.config() || mixer.config().agents != params.group {
        return Err(QNetError::Invalid(format!(
            "mixers of {:?} and {:?} for groups of {}",
            mixer.config(),
            target_mixer.config(),
            params.group
        )));
    }
    loss(
        online,
        target,
        Mix::Monotonic {
            mixer,
            target_mixer,
        },
        batch,
        params,
    )
}

/// How a group's values become the one the loss fits.
#[derive(Clone, Copy)]
enum Mix<'a> {
    /// Their mean (a group of one: the value itself).
    Mean,
    /// QMIX's network, with its target for the bootstrap.
    Monotonic {
        mixer: &'a Mixer,
        target_mixer: &'a Mixer,
    },
}

fn loss(
    online: &QNet,
    target: &QNet,
    mix: Mix<'_>,
    batch: &SequenceBatch,
    params: &DqnParams,
) -> Result<(Tensor, f64), QNetError> {
    let (n, burn_in, train) = check(online, target, batch, params)?;
    let graphs = &batch.graphs;
    let after = train + n;
    // Each net warms its own state on the burn-in. A window whose step before the trained part
    // is padding has no history (its trained part starts an episode): its state starts at zero,
    // as the agent's did, whatever the padding made of it.
    let history = (burn_in > 0).then(|| {
        batch
            .valid
            .narrow(1, dim(burn_in - 1), 1)
            .to_kind(Kind::Float)
            .view([dim(graphs.batch), 1])
    });
    let warm_graphs = if burn_in > 0 {
        Some(graphs.narrow_time(0, burn_in)?)
    } else {
        None
    };
    let warm = |net: &QNet| -> Result<Option<(Tensor, Tensor)>, QNetError> {
        match (&warm_graphs, &history) {
            (Some(g), Some(keep)) => {
                let (_, (h, c)) = tch::no_grad(|| net.f_forward(g, None))?;
                Ok(Some((h.detach() * keep, c.detach() * keep)))
            }
            _ => Ok(None),
        }
    };
    let rest = graphs.narrow_time(burn_in, after)?;
    let online_state = warm(online)?;
    let (q_online, _) = online.f_forward(&rest, online_state.as_ref().map(|(h, c)| (h, c)))?;
    let target_state = warm(target)?;
    let q_target =
        tch::no_grad(|| target.f_forward(&rest, target_state.as_ref().map(|(h, c)| (h, c))))?.0;

    let window = |t: &Tensor| t.narrow(1, dim(burn_in), dim(after)).to_kind(Kind::Float);
    let (rewards, done, valid) = (
        window(&batch.rewards),
        window(&batch.done),
        window(&batch.valid),
    );
    let steps = |t: &Tensor, k: usize| t.narrow(1, dim(k), dim(train));

    // Double DQN: the online net picks the bootstrap action, the target net values it.
    let best = q_online.detach().argmax(-1, true);
    let bootstrap = q_target.gather(2, &best, false).squeeze_dim(-1);
    let mut ret = Tensor::zeros([dim(graphs.batch), dim(train)], FLOAT_CPU);
    let mut alive = Tensor::ones([dim(graphs.batch), dim(train)], FLOAT_CPU);
    let mut ended = Tensor::zeros([dim(graphs.batch), dim(train)], FLOAT_CPU);
    let mut discount = 1.0;
    for k in 0..n {
        alive *= steps(&valid, k);
        ret += &alive * steps(&rewards, k) * discount;
        ended += &alive * steps(&done, k);
        alive *= 1.0 - steps(&done, k);
        discount *= params.gamma;
    }
    // 1 where the return reaches its bootstrap; `ended` is 1 where it stops at a done; a return
    // that runs into padding with neither has no target at all.
    let bootstraps = alive * steps(&valid, n);
    let actions = batch
        .actions
        .narrow(1, dim(burn_in), dim(train))
        .unsqueeze(-1);
    let q_taken = q_online
        .narrow(1, 0, dim(train))
        .gather(2, &actions, false)
        .squeeze_dim(-1);
    let covered = steps(&valid, 0) * (ended + &bootstraps);
    let margin = large_margin(
        &q_online.narrow(1, 0, dim(train)),
        &q_taken,
        &actions,
        &(steps(&valid, 0) * steps(&window(&batch.demonstrated), 0)),
        params,
    );
    let imitation = self_imitation(
        &q_taken,
        &steps(&window(&batch.returns), 0),
        &steps(&valid, 0),
        params,
    );

    // The group's windows side by side: `[G, train, group]`, and what they share, `[G, train]`.
    let (samples, group) = (dim(graphs.batch / params.group), dim(params.group));
    let side_by_side = |t: &Tensor| t.view([samples, group, dim(train)]).permute([0, 2, 1]);
    let shared = |t: &Tensor| t.view([samples, group, dim(train)]).select(1, 0);
    let mean = |t: &Tensor| side_by_side(t).mean_dim(-1, false, Kind::Float);
    let boot_values = steps(&bootstrap, n);
    let (q_taken, boot_value) = match mix {
        Mix::Mean => (mean(&q_taken), mean(&boot_values)),
        Mix::Monotonic {
            mixer,
            target_mixer,
        } => {
            let state = joint_state(&rest, params.group)?;
            let at = |k: usize| state.narrow(1, dim(k), dim(train));
            let q_tot = mixer.f_forward(&side_by_side(&q_taken), &at(0))?;
            let boot =
                tch::no_grad(|| target_mixer.f_forward(&side_by_side(&boot_values), &at(n)))?;
            (q_tot, boot)
        }
    };
    let target_value = (mean(&ret) + shared(&bootstraps) * boot_value * discount).detach();
    let covered = shared(&covered);
    let count = covered.sum(Kind::Float).clamp_min(1.0);
    let huber = q_taken.huber_loss(&target_value, Reduction::None, params.huber_delta);
    let weight = if params.negative_td_weight < 1.0 {
        let below = target_value
            .lt_tensor(&q_taken.detach())
            .to_kind(Kind::Float);
        &covered * (1.0 - below * (1.0 - params.negative_td_weight))
    } else {
        covered.shallow_clone()
    };
    let mut loss = (huber * weight).sum(Kind::Float) / &count;
    if let Some(margin) = margin {
        loss += margin;
    }
    if let Some(imitation) = imitation {
        loss += imitation;
    }
    let td_abs = ((q_taken.detach() - target_value).abs() * &covered).sum(Kind::Float) / count;
    Ok((loss, f64::try_from(td_abs)?))
}

/// `λ` times the mean large-margin loss over the `demonstrated` steps (`[B, train]` 0/1), from
/// the online values `q` (`[B, train, A]`), those of the actions taken (`[B, train]`) and the
/// actions (`[B, train, 1]`); `None` when λ is 0.
fn large_margin(
    q: &Tensor,
    q_taken: &Tensor,
    actions: &Tensor,
    demonstrated: &Tensor,
    params: &DqnParams,
) -> Option<Tensor> {
    if params.large_margin_weight <= 0.0 {
        return None;
    }
    let others = 1.0
        - actions
            .squeeze_dim(-1)
            .one_hot(dim(ACTIONS))
            .to_kind(Kind::Float);
    let shifted: Tensor = q + others * params.large_margin;
    let (best, _) = shifted.max_dim(-1, false);
    let count = demonstrated.sum(Kind::Float).clamp_min(1.0);
    Some(((best - q_taken) * demonstrated).sum(Kind::Float) / count * params.large_margin_weight)
}

/// `λ` times the mean Huber loss between each valid step's value of the action taken (`[B,
/// train]`) and the larger of its episode's return (`[B, train]`) and that value: zero where the
/// value is already at or above the return. `None` when λ is 0.
fn self_imitation(
    q_taken: &Tensor,
    returns: &Tensor,
    valid: &Tensor,
    params: &DqnParams,
) -> Option<Tensor> {
    if params.self_imitation_weight <= 0.0 {
        return None;
    }
    let bound = returns.maximum(&q_taken.detach());
    let huber = q_taken.huber_loss(&bound, Reduction::None, params.huber_delta);
    let count = valid.sum(Kind::Float).clamp_min(1.0);
    Some((huber * valid).sum(Kind::Float) / count * params.self_imitation_weight)
}

/// Validates the window and the tensors; returns `(n_step, burn_in, train_steps)`.
fn check(
    online: &QNet,
    target: &QNet,
    batch: &SequenceBatch,
    params: &DqnParams,
) -> Result<(usize, usize, usize), QNetError> {
    if online.config() != target.config() {
        return Err(QNetError::Invalid(
            "online and target networks have different configurations".into(),
        ));
    }
    if !(0.0..=1.0).contains(&params.gamma) {
        return Err(QNetError::Invalid(format!(
            "gamma {} is not in [0, 1]",
            params.gamma
        )));
    }
    if !(params.negative_td_weight > 0.0 && params.negative_td_weight <= 1.0) {
        return Err(QNetError::Invalid(format!(
            "negative_td_weight {} is not in (0, 1]",
            params.negative_td_weight
        )));
    }
    for (what, v) in [
        ("large_margin_weight", params.large_margin_weight),
        ("large_margin", params.large_margin),
        ("self_imitation_weight", params.self_imitation_weight),
    ] {
        if !(v >= 0.0 && v.is_finite()) {
            return Err(QNetError::Invalid(format!("{what} {v} is negative")));
        }
    }
    if !(params.huber_delta > 0.0 && params.huber_delta.is_finite()) {
        return Err(QNetError::Invalid(format!(
            "huber_delta {} is not positive",
            params.huber_delta
        )));
    }
    let (n, burn_in, train) = (params.n_step, batch.burn_in, batch.train_steps);
    if params.group == 0 || !batch.graphs.batch.is_multiple_of(params.group) {
        return Err(QNetError::Invalid(format!(
            "a batch of {} windows is not in groups of {}",
            batch.graphs.batch, params.group
        )));
    }
    if n == 0 || train == 0 {
        return Err(QNetError::Invalid(format!(
            "n_step ({n}) and train_steps ({train}) must be positive"
        )));
    }
    let graphs = &batch.graphs;
    graphs.check(online.config())?;
    if graphs.time != burn_in + train + n {
        return Err(QNetError::shape(
            "window T = burn_in + train_steps + n_step",
            format!("{burn_in} + {train} + {n}"),
            graphs.time,
        ));
    }
    let want = vec![dim(graphs.batch), dim(graphs.time)];
    for (what, t) in [
        ("actions", &batch.actions),
        ("rewards", &batch.rewards),
        ("done", &batch.done),
        ("valid", &batch.valid),
        ("demonstrated", &batch.demonstrated),
        ("returns", &batch.returns),
    ] {
        if t.size() != want {
            return Err(QNetError::shape(
                what,
                format!("{want:?}"),
                format!("{:?}", t.size()),
            ));
        }
    }
    let kind = batch.actions.f_kind()?;
    if kind != Kind::Int64 {
        return Err(QNetError::shape("actions", "Int64", format!("{kind:?}")));
    }
    let low = i64::try_from(batch.actions.min())?;
    let high = i64::try_from(batch.actions.max())?;
    if low < 0 || high >= dim(ACTIONS) {
        return Err(QNetError::Invalid(format!(
            "actions span {low}..={high}, outside 0..{ACTIONS}"
        )));
    }
    Ok((n, burn_in, train))
}
