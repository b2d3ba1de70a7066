//! CAN signal bindings: from frames to abstract states and from actions to
//! command frames (the table's binding section).
