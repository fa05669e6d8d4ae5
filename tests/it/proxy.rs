//! A TCP proxy in front of a server whose connections can all be cut at once, with new ones
//! refused for a while: to the client, the server crashed and came back. What it sees is a
//! [`Tally`] a test waits on ([`Proxy::until`]) rather than sleeping.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::watch;

/// What the proxy has seen so far.
#[derive(Clone, Copy, Debug, Default)]
pub struct Tally {
    /// Connections passed on to the server.
    pub accepted: usize,
    /// Connections refused (accepted and dropped at once) while down.
    pub refused: usize,
    /// Connections on which the server has sent its first bytes.
    pub answered: usize,
}

/// The proxy: its URL, and the switches of the crash.
pub struct Proxy {
    /// `http://127.0.0.1:PORT` of the proxy.
    pub url: String,
    cut: watch::Sender<u64>,
    down: Arc<AtomicBool>,
    tally: Arc<watch::Sender<Tally>>,
}

impl Proxy {
    /// What it has seen so far.
    pub fn tally(&self) -> Tally {
        *self.tally.borrow()
    }

    /// Returns once `ready` holds of the tally (a hang guard of 60 s says `what` did not come).
    pub async fn until(&self, what: &str, ready: impl Fn(&Tally) -> bool) {
        let mut seen = self.tally.subscribe();
        taskspace_tests::within(60, what, seen.wait_for(|t| ready(t)))
            .await
            .expect("the tally lives in the proxy");
    }

    /// The server "crashes": every open connection is cut and new ones are refused.
    pub fn crash(&self) {
        self.down.store(true, Ordering::SeqCst);
        self.cut.send_modify(|g| *g += 1);
    }

    /// The server is back: new connections go through again.
    pub fn come_back(&self) {
        self.down.store(false, Ordering::SeqCst);
    }
}

/// A proxy on 127.0.0.1:0 in front of `target` (`HOST:PORT`).
pub async fn proxy(target: String) -> Proxy {
    let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
    let url = format!("http://{}", listener.local_addr().unwrap());
    let (cut, cuts) = watch::channel(0u64);
    let down = Arc::new(AtomicBool::new(false));
    let tally = Arc::new(watch::Sender::new(Tally::default()));
    let (d, t) = (down.clone(), tally.clone());
    tokio::spawn(async move {
        loop {
            let Ok((inbound, _)) = listener.accept().await else {
                return;
            };
            if d.load(Ordering::SeqCst) {
                drop(inbound);
                t.send_modify(|t| t.refused += 1);
                continue;
            }
            t.send_modify(|t| t.accepted += 1);
            let mut cuts = cuts.clone();
            cuts.borrow_and_update(); // only cuts after this connection opened count
            let (target, t) = (target.clone(), t.clone());
            tokio::spawn(async move {
                let Ok(outbound) = TcpStream::connect(&target).await else {
                    return;
                };
                tokio::select! {
                    _ = pipe(inbound, outbound, &t) => {}
                    _ = cuts.changed() => {}
                }
            });
        }
    });
    Proxy {
        url,
        cut,
        down,
        tally,
    }
}

/// Copies both ways until either side closes, counting the server's first bytes.
async fn pipe(inbound: TcpStream, outbound: TcpStream, tally: &watch::Sender<Tally>) {
    let (mut from_client, mut to_client) = inbound.into_split();
    let (mut from_server, mut to_server) = outbound.into_split();
    let up = tokio::io::copy(&mut from_client, &mut to_server);
    let down = async {
        let mut buf = vec![0u8; 16 * 1024];
        let mut first = true;
        loop {
            let n = from_server.read(&mut buf).await?;
            if n == 0 {
                return Ok::<(), std::io::Error>(());
            }
            if std::mem::take(&mut first) {
                tally.send_modify(|t| t.answered += 1);
            }
            to_client.write_all(&buf[..n]).await?;
        }
    };
    tokio::select! {
        _ = up => {}
        _ = down => {}
    }
}
