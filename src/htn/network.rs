//! Partially ordered task networks as SHOP2 keeps them: a sequence of
//! items, each a task or an unordered group of sequences, nested. The tasks
//! with no predecessor (the *top* tasks) are the first task of a sequence,
//! or the top tasks of every sequence of a group that comes first.
//!
//! The network is persistent: reducing a task builds a new root sharing
//! everything but the path to that task, in arenas that backtracking
//! truncates ([`NetMark`]), so a search node costs the length of the path,
//! not the size of the network. Tasks are ids the caller hands out.

/// The empty sequence.
pub const END: u32 = u32::MAX;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Item {
    Task(u32),
    /// an unordered group: `len` sequence heads from `start` in `kids`
    Group(u32, u32),
}

#[derive(Debug, Clone, Copy)]
struct Cell {
    item: Item,
    next: u32,
}

/// The arenas of the networks of one search.
#[derive(Debug, Clone, Default)]
pub struct Network {
    cells: Vec<Cell>,
    kids: Vec<u32>,
}

/// A mark to truncate the arenas to.
#[derive(Debug, Clone, Copy)]
pub struct NetMark {
    cells: u32,
    kids: u32,
}

impl Network {
    pub fn mark(&self) -> NetMark {
        NetMark { cells: self.cells.len() as u32, kids: self.kids.len() as u32 }
    }

    pub fn undo(&mut self, m: NetMark) {
        self.cells.truncate(m.cells as usize);
        self.kids.truncate(m.kids as usize);
    }

    /// The sequence `task` then `tail`.
    pub fn task(&mut self, task: u32, tail: u32) -> u32 {
        self.push(Item::Task(task), tail)
    }

    /// The sequence (unordered group of `seqs`) then `tail`; empty
    /// sequences are left out, and an empty group is no item at all.
    pub fn group(&mut self, seqs: &[u32], tail: u32) -> u32 {
        let start = self.kids.len() as u32;
        self.kids.extend(seqs.iter().copied().filter(|&s| s != END));
        let len = self.kids.len() as u32 - start;
        if len == 0 {
            return tail;
        }
        self.push(Item::Group(start, len), tail)
    }

    fn push(&mut self, item: Item, next: u32) -> u32 {
        self.cells.push(Cell { item, next });
        self.cells.len() as u32 - 1
    }

    /// Appends the top tasks of `seq` to `out`, in the order written.
    pub fn tops(&self, seq: u32, out: &mut Vec<u32>) {
        if seq == END {
            return;
        }
        match self.cells[seq as usize].item {
            Item::Task(t) => out.push(t),
            Item::Group(start, len) => {
                for k in start..start + len {
                    self.tops(self.kids[k as usize], out);
                }
            }
        }
    }

    /// `repl` then `tail`: `repl`'s cells copied in front of `tail`.
    fn concat(&mut self, repl: u32, tail: u32) -> u32 {
        if repl == END {
            return tail;
        }
        let c = self.cells[repl as usize];
        let rest = self.concat(c.next, tail);
        self.push(c.item, rest)
    }

    /// The network `seq` with top task `task` replaced by the sequence
    /// `repl` (`END` to remove it); `None` if `task` is not a top task.
    pub fn replace(&mut self, seq: u32, task: u32, repl: u32) -> Option<u32> {
        if seq == END {
            return None;
        }
        let c = self.cells[seq as usize];
        match c.item {
            Item::Task(t) if t == task => Some(self.concat(repl, c.next)),
            Item::Task(_) => None,
            Item::Group(start, len) => {
                for i in 0..len {
                    let kid = self.kids[(start + i) as usize];
                    if let Some(new_kid) = self.replace(kid, task, repl) {
                        let kids: Vec<u32> =
                            (0..len).map(|j| if j == i { new_kid } else { self.kids[(start + j) as usize] }).collect();
                        return Some(self.group(&kids, c.next));
                    }
                }
                None
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tops(n: &Network, s: u32) -> Vec<u32> {
        let mut v = Vec::new();
        n.tops(s, &mut v);
        v
    }

    #[test]
    fn an_unordered_group_exposes_every_first_task_and_reductions_share_the_rest() {
        let mut n = Network::default();
        // (:ordered (:unordered (:ordered 1 2) 3) 4)
        let four = n.task(4, END);
        let one_two = {
            let two = n.task(2, END);
            n.task(1, two)
        };
        let three = n.task(3, END);
        let root = n.group(&[one_two, three], four);
        assert_eq!(tops(&n, root), vec![1, 3]);
        let m = n.mark();
        let r1 = n.replace(root, 1, END).unwrap();
        assert_eq!(tops(&n, r1), vec![2, 3]);
        let r2 = n.replace(r1, 3, END).unwrap();
        assert_eq!(tops(&n, r2), vec![2]);
        let r3 = n.replace(r2, 2, END).unwrap();
        assert_eq!(tops(&n, r3), vec![4]);
        assert!(n.replace(r3, 2, END).is_none());
        // replacing 3 by (5 6) keeps 1 beside it
        let six = n.task(6, END);
        let five_six = n.task(5, six);
        let r = n.replace(root, 3, five_six).unwrap();
        assert_eq!(tops(&n, r), vec![1, 5]);
        n.undo(m);
        assert_eq!(tops(&n, root), vec![1, 3]);
    }
}
