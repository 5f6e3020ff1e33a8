//! Liveliness: tokens that vanish with their process, and watchers of them, the crash detector of
//! the lock protocol and of the world's and learner's waits.

use tokio::sync::mpsc;
use zenoh::sample::SampleKind;

use crate::bus::Bus;
use crate::error::{BusError, zenoh_err};

impl Bus {
    /// Declares a liveliness token: peers watching a matching expression see it appear now and
    /// vanish when this process dies (at once) or freezes (after the transport lease).
    pub async fn token(&self, key: &str) -> Result<zenoh::liveliness::LivelinessToken, BusError> {
        self.session
            .liveliness()
            .declare_token(key)
            .await
            .map_err(zenoh_err)
    }

    /// Watches liveliness tokens under a key expression, current ones included.
    pub async fn watch(&self, key_expr: &str) -> Result<Liveliness, BusError> {
        let (tx, rx) = mpsc::unbounded_channel();
        let subscriber = self
            .session
            .liveliness()
            .declare_subscriber(key_expr)
            .history(true)
            .callback(move |sample| {
                let alive = sample.kind() == SampleKind::Put;
                let _ = tx.send((sample.key_expr().as_str().to_owned(), alive));
            })
            .await
            .map_err(zenoh_err)?;
        Ok(Liveliness {
            rx,
            _subscriber: subscriber,
        })
    }
}

/// Liveliness changes under a key expression: `(key, alive)`.
pub struct Liveliness {
    rx: mpsc::UnboundedReceiver<(String, bool)>,
    _subscriber: zenoh::pubsub::Subscriber<()>,
}

impl Liveliness {
    /// The next change, or `None` once the session is closed.
    pub async fn recv(&mut self) -> Option<(String, bool)> {
        self.rx.recv().await
    }
}
