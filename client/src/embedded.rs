//! The embedded default: services started in-process on loopback ports, so the commands work
//! with no setup. They are real gRPC servers; the client talks to them over TCP.

use tokio::net::TcpListener;
use tokio::sync::oneshot;

/// A server running in this process until dropped.
pub struct Embedded {
    /// `http://127.0.0.1:PORT`.
    pub url: String,
    stop: Option<oneshot::Sender<()>>,
}

impl Drop for Embedded {
    fn drop(&mut self) {
        if let Some(tx) = self.stop.take() {
            let _ = tx.send(());
        }
    }
}

/// Starts a planner server on a free loopback port.
pub async fn start_planner(limits: taskspace_server::Limits) -> anyhow::Result<Embedded> {
    let listener = TcpListener::bind("127.0.0.1:0").await?;
    let url = format!("http://{}", listener.local_addr()?);
    let (tx, rx) = oneshot::channel::<()>();
    tokio::spawn(async move {
        if let Err(e) = taskspace_server::serve(listener, limits, async {
            let _ = rx.await;
        })
        .await
        {
            tracing::error!(error = %e, "embedded planner stopped");
        }
    });
    Ok(Embedded {
        url,
        stop: Some(tx),
    })
}

/// Starts a sim bridge on a free loopback port.
pub async fn start_sim() -> anyhow::Result<Embedded> {
    let listener = TcpListener::bind("127.0.0.1:0").await?;
    let url = format!("http://{}", listener.local_addr()?);
    let (tx, rx) = oneshot::channel::<()>();
    tokio::spawn(async move {
        if let Err(e) = taskspace_sim::serve(listener, taskspace_sim::DEFAULT_MAX_WORLDS, async {
            let _ = rx.await;
        })
        .await
        {
            tracing::error!(error = %e, "embedded sim stopped");
        }
    });
    Ok(Embedded {
        url,
        stop: Some(tx),
    })
}
