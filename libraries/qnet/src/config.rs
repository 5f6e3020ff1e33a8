//! The network's sizes and the per-arena recurrent state.

use serde::{Deserialize, Serialize};
use swarmbridge_task::ObservationLayout;

/// The network's sizes. The observation sizes come from the task's [`ObservationLayout`]; two
/// networks exchange weights only if their configurations are equal. A checkpoint serves any
/// configuration with the same weight shapes ([`QNetConfig::cannot_serve`]): `max_nodes` is
/// padding, not a weight shape.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct QNetConfig {
    /// Node slots per graph, `N + 2`.
    pub max_nodes: usize,
    /// Features per node.
    pub node_features: usize,
    /// Features per edge.
    pub edge_features: usize,
    /// Width of node embeddings and of the head's hidden layers.
    pub hidden: usize,
    /// Attention heads; `hidden` must divide evenly among them.
    pub heads: usize,
    /// Width of the LSTM state.
    pub lstm_hidden: usize,
}

/// Why a [`QNetConfig`] cannot build a network.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum ConfigError {
    /// A size is zero.
    #[error("{0} must be positive")]
    Zero(&'static str),
    /// The heads do not split the embedding evenly.
    #[error("hidden ({hidden}) is not a multiple of heads ({heads})")]
    Heads {
        /// Embedding width.
        hidden: usize,
        /// Heads.
        heads: usize,
    },
}

impl QNetConfig {
    /// Default embedding width (DESIGN §7's earlier GAT+LSTM DQN work).
    pub const DEFAULT_HIDDEN: usize = 64;
    /// Default attention heads.
    pub const DEFAULT_HEADS: usize = 4;
    /// Default LSTM width.
    pub const DEFAULT_LSTM_HIDDEN: usize = 64;

    /// The default network for a task's observations.
    pub fn for_layout(layout: &ObservationLayout) -> Self {
        Self {
            max_nodes: layout.max_nodes(),
            node_features: layout.node_features(),
            edge_features: layout.edge_features(),
            hidden: Self::DEFAULT_HIDDEN,
            heads: Self::DEFAULT_HEADS,
            lstm_hidden: Self::DEFAULT_LSTM_HIDDEN,
        }
    }

    /// Why a network with this configuration's weights cannot act on observations of `wanted`,
    /// or `None` if it can. Every size but `max_nodes` shapes a weight; the node slots are
    /// padding of each batch (every weight is shared across slots and the attention masks the
    /// empty ones), so a policy trained at one N acts at any N whose nodes and edges have its
    /// features. Node features do grow with N under one-hot agent ids.
    pub fn cannot_serve(&self, wanted: &Self) -> Option<String> {
        let differ: Vec<String> = self
            .weight_shapes()
            .into_iter()
            .zip(wanted.weight_shapes())
            .filter(|((_, have), (_, want))| have != want)
            .map(|((name, have), (_, want))| format!("{name} {have} where {want} are needed"))
            .collect();
        (!differ.is_empty()).then(|| differ.join(", "))
    }

    fn weight_shapes(&self) -> [(&'static str, usize); 5] {
        [
            ("node_features", self.node_features),
            ("edge_features", self.edge_features),
            ("hidden", self.hidden),
            ("heads", self.heads),
            ("lstm_hidden", self.lstm_hidden),
        ]
    }

    /// Checks that the sizes make a network.
    pub fn validate(&self) -> Result<(), ConfigError> {
        for (name, value) in [
            ("max_nodes", self.max_nodes),
            ("node_features", self.node_features),
            ("edge_features", self.edge_features),
            ("hidden", self.hidden),
            ("heads", self.heads),
            ("lstm_hidden", self.lstm_hidden),
        ] {
            if value == 0 {
                return Err(ConfigError::Zero(name));
            }
        }
        if !self.hidden.is_multiple_of(self.heads) {
            return Err(ConfigError::Heads {
                hidden: self.hidden,
                heads: self.heads,
            });
        }
        Ok(())
    }
}

/// One agent's LSTM state between decisions, as plain data so the agent process keeps one per
/// arena without holding tensors (and can reset, copy or log it freely).
#[derive(Debug, Clone, PartialEq)]
pub struct RecurrentState {
    /// Hidden state, `lstm_hidden` values.
    pub h: Vec<f32>,
    /// Cell state, `lstm_hidden` values.
    pub c: Vec<f32>,
}

impl RecurrentState {
    /// The state at an episode's start.
    pub fn zeros(config: &QNetConfig) -> Self {
        Self {
            h: vec![0.0; config.lstm_hidden],
            c: vec![0.0; config.lstm_hidden],
        }
    }

    /// Back to an episode's start, keeping the buffers.
    pub fn reset(&mut self) {
        self.h.fill(0.0);
        self.c.fill(0.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarmbridge_task::{FilterFeature, IdEncoding, ObservationConfig, TaskConfig};

    #[test]
    fn defaults_follow_the_layout() {
        let task = TaskConfig {
            agents: 3,
            observation: ObservationConfig {
                filter_feature: FilterFeature::Edge,
                ..ObservationConfig::default()
            },
            ..TaskConfig::default()
        };
        let config = QNetConfig::for_layout(&ObservationLayout::new(&task));
        assert_eq!(
            (config.max_nodes, config.node_features, config.edge_features),
            (5, 11, 4)
        );
        assert_eq!(
            (config.hidden, config.heads, config.lstm_hidden),
            (64, 4, 64)
        );
        assert_eq!(config.validate(), Ok(()));
        let state = RecurrentState::zeros(&config);
        assert_eq!((state.h.len(), state.c.len()), (64, 64));
    }

    /// A network serves any N of the same features; one-hot ids tie it to its N.
    #[test]
    fn a_network_serves_every_n_of_its_features() {
        let config = |agents, id| {
            let task = TaskConfig {
                agents,
                observation: ObservationConfig {
                    id,
                    ..ObservationConfig::default()
                },
                ..TaskConfig::default()
            };
            QNetConfig::for_layout(&ObservationLayout::new(&task))
        };
        let trained = config(3, IdEncoding::default());
        for n in [1, 5, 10, 20] {
            assert_eq!(
                trained.cannot_serve(&config(n, IdEncoding::default())),
                None
            );
        }
        let one_hot = config(3, IdEncoding::OneHot);
        let why = one_hot.cannot_serve(&config(5, IdEncoding::OneHot));
        assert!(
            why.as_ref().is_some_and(|w| w.starts_with("node_features")),
            "{why:?}"
        );
        assert_eq!(one_hot.cannot_serve(&one_hot), None);
    }

    #[test]
    fn unusable_sizes_are_refused() {
        let mut config = QNetConfig {
            max_nodes: 5,
            node_features: 11,
            edge_features: 4,
            hidden: 30,
            heads: 4,
            lstm_hidden: 8,
        };
        assert_eq!(
            config.validate(),
            Err(ConfigError::Heads {
                hidden: 30,
                heads: 4
            })
        );
        config.hidden = 32;
        config.lstm_hidden = 0;
        assert_eq!(config.validate(), Err(ConfigError::Zero("lstm_hidden")));
    }
}
