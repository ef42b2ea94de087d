//! Sensor models, protocol and recordings (to be built in issue 3).
