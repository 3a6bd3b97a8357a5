//! A general SHOP-style total-order HTN planner.
