//! A service's live figures as something to wait on: the service says when one of them moved
//! ([`Activity::moved`]), and a caller that must know the service reached a state — a drain, a
//! supervisor, a test — waits for it ([`Activity::until`]) instead of polling on a timer.

use std::sync::Arc;
use tokio::sync::watch;

/// The signal a service raises each time one of its figures moves (clones share it).
#[derive(Clone, Debug)]
pub struct Activity {
    changed: Arc<watch::Sender<()>>,
}

impl Default for Activity {
    fn default() -> Self {
        Activity {
            changed: Arc::new(watch::Sender::new(())),
        }
    }
}

impl Activity {
    /// One of the figures moved: wakes every waiter to look again.
    pub fn moved(&self) {
        self.changed.send_replace(());
    }

    /// Returns once `ready` holds, looked at now and again each time a figure moves. A state
    /// that never comes waits for ever: bound it with a timeout where it may not come.
    pub async fn until(&self, ready: impl Fn() -> bool) {
        // Subscribed before the first look: a move between the look and the wait still wakes.
        let mut changes = self.changed.subscribe();
        while !ready() {
            // The sender lives in `self`, so the channel cannot close while we wait.
            let _ = changes.changed().await;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::time::Duration;

    #[tokio::test]
    async fn a_waiter_wakes_when_the_figure_it_waits_for_moves() {
        let activity = Activity::default();
        let count = Arc::new(AtomicUsize::new(0));
        let (a, c) = (activity.clone(), count.clone());
        let bump = tokio::spawn(async move {
            for _ in 0..3 {
                tokio::task::yield_now().await;
                c.fetch_add(1, Ordering::SeqCst);
                a.moved();
            }
        });
        tokio::time::timeout(
            Duration::from_secs(10),
            activity.until(|| count.load(Ordering::SeqCst) == 3),
        )
        .await
        .expect("woken by the third move");
        bump.await.unwrap();
    }

    #[tokio::test]
    async fn a_state_already_reached_returns_at_once_and_one_never_moved_to_waits() {
        let activity = Activity::default();
        activity.until(|| true).await;
        let never = tokio::time::timeout(Duration::from_millis(20), activity.until(|| false));
        assert!(never.await.is_err(), "nothing moved, so it still waits");
    }
}
