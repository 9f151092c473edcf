//! The live view: the log's channels served on the Foxglove SDK's WebSocket server
//! (`foxglove.sdk.v1`), which Foxglove connects to at ws://ADDRESS.

use std::net::SocketAddr;
#[cfg(feature = "live")]
use std::sync::Arc;

#[cfg(feature = "live")]
use foxglove::Context;

use super::LogError;

/// A running server.
pub(super) struct Server {
    #[cfg(feature = "live")]
    handle: foxglove::WebSocketServerHandle,
    address: SocketAddr,
}

impl Server {
    /// Starts the server at `address` (port 0: a free one) on the channels of `context`.
    #[cfg(feature = "live")]
    pub(super) fn start(context: &Arc<Context>, address: SocketAddr) -> Result<Server, LogError> {
        let handle = context
            .websocket_server()
            .name("tpik")
            .bind(address.ip().to_string(), address.port())
            .start_blocking()
            .map_err(|e| LogError::Live {
                address,
                reason: e.to_string(),
            })?;
        let address = SocketAddr::new(address.ip(), handle.port());
        Ok(Server { handle, address })
    }

    /// Without the `live` feature: an error saying so.
    #[cfg(not(feature = "live"))]
    pub(super) fn start(
        _: &std::sync::Arc<foxglove::Context>,
        address: SocketAddr,
    ) -> Result<Server, LogError> {
        Err(LogError::Live {
            address,
            reason: "tpik-sim was built without its `live` feature".into(),
        })
    }

    /// The address it listens on.
    pub(super) fn address(&self) -> SocketAddr {
        self.address
    }

    /// Stops it, waiting for its connections to close.
    pub(super) fn stop(self) {
        #[cfg(feature = "live")]
        self.handle.stop().wait_blocking();
    }
}
