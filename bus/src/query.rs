//! Queryables and queries: a service answers requests on a key, a client asks and gathers the replies.
//!
//! Replies travel with the query's QoS, so [`Bus::get`] asks with `CongestionControl::Block` and priority
//! `Data` (bulk), as the rest of the system's data. An error reply carries a UTF-8 message.

use crate::{Bus, BusError};
use sitetwin_proto::WireMessage;
use std::time::Duration;
use zenoh::handlers::{FifoChannel, FifoChannelHandler};
use zenoh::qos::{CongestionControl, Priority};
use zenoh::query::{Query, Queryable};

/// Capacity of a queryable's queue of pending queries.
pub const QUERY_QUEUE: usize = 64;

/// What one replier said to a [`Bus::get`].
#[derive(Debug, Clone, PartialEq)]
pub enum Reply<R> {
    /// A reply that decoded as `R`.
    Ok(R),
    /// An error reply: the replier's message.
    Err(String),
    /// A reply whose payload did not decode as `R`.
    Undecodable(String),
}

impl Bus {
    /// Declares a queryable on `key`; queries queue in a bounded FIFO of [`QUERY_QUEUE`].
    pub async fn queryable(
        &self,
        key: &str,
    ) -> Result<Queryable<FifoChannelHandler<Query>>, BusError> {
        self.session()
            .declare_queryable(key)
            .with(FifoChannel::new(QUERY_QUEUE))
            .await
            .map_err(|e| BusError::Io {
                op: "declare_queryable",
                key: key.to_string(),
                reason: e.to_string(),
            })
    }

    /// Answers `query` with `msg` on `key` (which must intersect the query's key); returns the encoded size.
    pub async fn reply<M: WireMessage>(
        &self,
        query: &Query,
        key: &str,
        msg: &M,
    ) -> Result<usize, BusError> {
        let bytes = msg.encode();
        let len = bytes.len();
        query.reply(key, bytes).await.map_err(|e| BusError::Io {
            op: "reply",
            key: key.to_string(),
            reason: e.to_string(),
        })?;
        self.count(len);
        Ok(len)
    }

    /// Answers `query` with an error reply carrying `message` (UTF-8).
    pub async fn reply_err(&self, query: &Query, message: &str) -> Result<(), BusError> {
        query
            .reply_err(message.as_bytes().to_vec())
            .await
            .map_err(|e| BusError::Io {
                op: "reply_err",
                key: query.key_expr().to_string(),
                reason: e.to_string(),
            })
    }

    /// Sends `request` as the payload of a query on `key` and gathers every reply until the repliers are
    /// done or `timeout` passes.
    pub async fn get<Q: WireMessage, R: WireMessage>(
        &self,
        key: &str,
        request: &Q,
        timeout: Duration,
    ) -> Result<Vec<Reply<R>>, BusError> {
        self.get_bytes(key, request.encode(), timeout)
            .await
            .map(|replies| {
                replies
                    .into_iter()
                    .map(|r| match r {
                        Ok(bytes) => R::decode(&bytes)
                            .map_or_else(|e| Reply::Undecodable(e.to_string()), Reply::Ok),
                        Err(message) => Reply::Err(message),
                    })
                    .collect()
            })
    }

    /// As [`Bus::get`] with a raw payload; each reply is its payload or an error reply's message.
    pub async fn get_bytes(
        &self,
        key: &str,
        payload: Vec<u8>,
        timeout: Duration,
    ) -> Result<Vec<Result<Vec<u8>, String>>, BusError> {
        let replies = self
            .session()
            .get(key)
            .payload(payload)
            .congestion_control(CongestionControl::Block)
            .priority(Priority::Data)
            .timeout(timeout)
            .await
            .map_err(|e| BusError::Io {
                op: "get",
                key: key.to_string(),
                reason: e.to_string(),
            })?;
        let mut out = Vec::new();
        while let Ok(reply) = replies.recv_async().await {
            out.push(match reply.result() {
                Ok(sample) => Ok(sample.payload().to_bytes().into_owned()),
                Err(err) => Err(String::from_utf8_lossy(&err.payload().to_bytes()).into_owned()),
            });
        }
        Ok(out)
    }
}
