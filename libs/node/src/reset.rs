//! The `~/reset` service (`std_srvs/srv/Trigger`) of every node. The service thread hands the
//! request to the node's own loop and waits (bounded) for its answer, so the reply says what was
//! actually done.

use limbact_msgs::std_srvs::{TriggerRequest, TriggerResponse};
use limbact_ros::services::{ServiceDef, ServiceServer};
use limbact_ros::{NodeError, RosNode};
use std::sync::mpsc;
use std::time::Duration;

/// A reset asked for; answer it with [`ResetRequest::done`].
pub struct ResetRequest {
    reply: mpsc::Sender<TriggerResponse>,
}

impl ResetRequest {
    pub fn done(self, success: bool, message: impl Into<String>) {
        // the caller may have given up waiting: nothing to do then
        let _ = self.reply.send(TriggerResponse {
            success,
            message: message.into(),
        });
    }
}

/// How long the service thread waits for the node loop before answering "busy".
pub const RESET_ANSWER_TIMEOUT: Duration = Duration::from_secs(2);

/// Starts `~/reset`; the receiver yields the requests for the node loop to handle.
pub fn serve_reset(
    node: &mut RosNode,
) -> Result<(ServiceServer, mpsc::Receiver<ResetRequest>), NodeError> {
    serve_reset_answering_within(node, RESET_ANSWER_TIMEOUT)
}

/// [`serve_reset`] for a node whose reset takes longer than [`RESET_ANSWER_TIMEOUT`] (e.g. the
/// EtherCAT driver scans its bus again): the service thread waits up to `answer_timeout` for it.
pub fn serve_reset_answering_within(
    node: &mut RosNode,
    answer_timeout: Duration,
) -> Result<(ServiceServer, mpsc::Receiver<ResetRequest>), NodeError> {
    let late = format!(
        "node loop did not answer within {:.1} s",
        answer_timeout.as_secs_f64()
    );
    let name = node.resolve(crate::topics::RESET)?;
    let (tx, rx) = mpsc::channel::<ResetRequest>();
    let tx = std::sync::Mutex::new(tx);
    let def = ServiceDef::new(name, move |_req: &TriggerRequest| {
        let (reply, answer) = mpsc::channel();
        let sent = tx
            .lock()
            .map(|t| t.send(ResetRequest { reply }).is_ok())
            .unwrap_or(false);
        if !sent {
            return TriggerResponse {
                success: false,
                message: "node is shutting down".into(),
            };
        }
        answer
            .recv_timeout(answer_timeout)
            .unwrap_or_else(|_| TriggerResponse {
                success: false,
                message: late.clone(),
            })
    });
    let server = node.serve(vec![def])?;
    Ok((server, rx))
}
