//! The node's time source: the wall clock, or `/clock` (`rosgraph_msgs/msg/Clock`) when the
//! parameter `use_sim_time` is true — as rclcpp: simulation time is 0 until the first `/clock`
//! message arrives, and switching `use_sim_time` at run time takes effect at once.
//!
//! In a process whose nodes share their participant (the container, [`crate::participant`]) a
//! hosted simulator also hands its `/clock` value over in-process ([`set_in_process`]), and writes
//! it on DDS only while a reader outside the process is known (issue 25): the hosted nodes take
//! their simulation time from the in-process value once there is one.

use crate::params::{Params, WeakParams, USE_SIM_TIME};
use limbact_msgs::builtin_interfaces::Time;
use limbact_msgs::rosgraph_msgs::Clock;
use ros2_client::Subscription;
use std::sync::{Arc, Mutex};

/// The last `/clock` value a simulator of this process handed over ([`set_in_process`]).
static IN_PROCESS: Mutex<Option<Time>> = Mutex::new(None);

/// Hands a `/clock` value to the nodes of this process (the simulator hosted in a container).
pub fn set_in_process(t: Time) {
    *IN_PROCESS.lock().unwrap_or_else(|e| e.into_inner()) = Some(t);
}

fn in_process() -> Option<Time> {
    *IN_PROCESS.lock().unwrap_or_else(|e| e.into_inner())
}

struct ClockInner {
    subscription: Mutex<Subscription<Clock>>,
    latest: Mutex<Option<Time>>,
    /// Weak: the parameters refer back to this clock (event stamps).
    params: WeakParams,
}

/// Cheap to clone; `now()` may be called from any thread.
#[derive(Clone)]
pub struct NodeClock(Arc<ClockInner>);

impl NodeClock {
    pub(crate) fn new(subscription: Subscription<Clock>, params: Params) -> Self {
        Self(Arc::new(ClockInner {
            subscription: Mutex::new(subscription),
            latest: Mutex::new(None),
            params: params.downgrade(),
        }))
    }

    /// The newest `/clock` value received, after reading whatever has arrived (the in-process
    /// value of a hosted simulator once there is one).
    pub fn sim_time(&self) -> Option<Time> {
        let sub = self
            .0
            .subscription
            .lock()
            .unwrap_or_else(|e| e.into_inner());
        let mut latest = self.0.latest.lock().unwrap_or_else(|e| e.into_inner());
        loop {
            match sub.take() {
                Ok(Some((clock, _info))) => *latest = Some(clock.clock),
                Ok(None) => break,
                Err(e) => {
                    log::warn!("/clock: cannot read a message: {e}");
                    break;
                }
            }
        }
        in_process().or(*latest)
    }

    pub fn use_sim_time(&self) -> bool {
        self.0
            .params
            .upgrade()
            .is_some_and(|p| p.bool(USE_SIM_TIME).unwrap_or(false))
    }

    /// Now, on the node's time source.
    pub fn now(&self) -> Time {
        if self.use_sim_time() {
            self.sim_time().unwrap_or_default()
        } else {
            Time::now_system()
        }
    }
}
