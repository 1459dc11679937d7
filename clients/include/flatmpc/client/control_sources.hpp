// Where the vehicle's control comes from (ControlSource of simulator.hpp):
// the embedded store through the facade, the online QP, a server, or a
// server backed by an embedded store. Each source times itself.
#pragma once

#include <functional>

#include "flatmpc/client/client.hpp"
#include "flatmpc/client/simulator.hpp"
#include "flatmpc/flatmpc.hpp"
#include "flatmpc/index/online_mpc.hpp"

namespace flatmpc::client {

// The explicit law of a store; the walk locator starts from the hint. The
// controller must outlive the source.
ControlSource embedded_source(const Controller& controller, index::LookupMode mode);

// The MPC solved online at every step (the QP baseline); region is -1.
ControlSource online_source(index::OnlineMpc mpc, index::LookupMode mode);

// A server; lookup_ns is the round trip. The hint travels with HTTP queries;
// over TCP the server keeps each connection's last region itself, and the
// binary protocol is strict (an outside state gets no control). With the
// vehicle's model, an answer that does not fit it (check_answer of
// answer_check.hpp: thrust or attitude outside U, u not phi_psi(v)) is the
// source failing, as a server gone is. The client and the model must outlive
// the source.
ControlSource remote_source(ControlClient& client, index::LookupMode mode,
                            const index::Model* model = nullptr);

// primary until it fails, then backup for the rest of the run; on_switch is
// told once, with primary's error.
ControlSource with_fallback(ControlSource primary, ControlSource backup,
                            std::function<void(const index::Error&)> on_switch);

}  // namespace flatmpc::client
