//! The controller: control variables, topological routes, the control automaton, goal projection, policy.
