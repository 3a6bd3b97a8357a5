//! Owned plans and decomposition trees, as the search hands them out, and
//! their text and JSON forms.

use serde_json::{json, Value};

use super::term::Atom;

/// One node of a decomposition tree: a task and how it was reduced.
#[derive(Debug, Clone, PartialEq)]
pub struct TreeNode {
    pub task: Atom,
    /// `None` for a primitive task; else the method's task name and branch name.
    pub method: Option<(String, String)>,
    pub parent: Option<usize>,
    pub children: Vec<usize>,
}

/// A plan: the ground operator instances in order, their costs, and
/// (when asked for) the decomposition tree that produced it.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    pub steps: Vec<Atom>,
    pub step_costs: Vec<f64>,
    pub cost: f64,
    /// Nodes of the tree; roots are the problem's tasks (no parent).
    pub tree: Vec<TreeNode>,
}

impl Plan {
    /// The root nodes of the decomposition tree, in order.
    pub fn roots(&self) -> impl Iterator<Item = usize> + '_ {
        self.tree.iter().enumerate().filter(|(_, n)| n.parent.is_none()).map(|(i, _)| i)
    }

    pub fn to_json(&self, with_tree: bool) -> Value {
        let steps: Vec<String> = self.steps.iter().map(|s| s.to_string()).collect();
        let mut v = json!({"cost": self.cost, "steps": steps});
        if with_tree {
            let roots: Vec<Value> = self.roots().map(|r| self.node_json(r)).collect();
            v["tree"] = Value::Array(roots);
        }
        v
    }

    fn node_json(&self, i: usize) -> Value {
        let n = &self.tree[i];
        let mut v = json!({"task": n.task.to_string()});
        if let Some((_, branch)) = &n.method {
            v["method"] = json!(branch);
            v["subtasks"] = Value::Array(n.children.iter().map(|&c| self.node_json(c)).collect());
        }
        v
    }

    /// The tree as indented text, one task per line.
    pub fn tree_text(&self) -> String {
        let mut out = String::new();
        for r in self.roots() {
            self.node_text(r, 0, &mut out);
        }
        out
    }

    fn node_text(&self, i: usize, depth: usize, out: &mut String) {
        let n = &self.tree[i];
        out.push_str(&"  ".repeat(depth));
        out.push_str(&n.task.to_string());
        if let Some((_, branch)) = &n.method {
            out.push_str(&format!("  [{branch}]"));
        }
        out.push('\n');
        for &c in &n.children {
            self.node_text(c, depth + 1, out);
        }
    }
}
