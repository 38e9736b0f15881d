// sim/kernel.h: the ercube cycle-based simulation kernel.
//
// A clocked world of modules. Each cycle the simulator calls evaluate() on every awake module
// (evaluate phase), then commits what was written (update phase). Everything a module writes in
// cycle t (Register::write, Out::push, In::pop freeing space) becomes visible to other modules in
// cycle t+1 or later, so results never depend on the order modules are evaluated in.
// docs/sim-kernel.md has the full semantics.
//
// Usage:
//
//   struct Stage : sim::Module {
//     sim::In<int> in{*this, "in"};
//     sim::Out<int> out{*this, "out"};
//     sim::Register<int> count{*this, "count", 0};
//     using Module::Module;
//     void evaluate(sim::Cycle) override {
//       if (!in.canPop()) return sleep();          // idle; woken when a word arrives
//       if (!out.canPush()) return stall("out_full"); // back-pressure (could also sleep())
//       out.push(in.pop() + 1); count.write(count.read() + 1); busy();
//     }
//   };
//   sim::Simulator s;
//   sim::Module top(s, "top");                     // plain hierarchy node (never evaluated)
//   auto& a = s.add<Stage>(top, "a"); auto& b = s.add<Stage>(top, "b");   // "top.a", "top.b"
//   sim::Channel<int> ab(s, "top.ab", /*latency*/ 3, /*width*/ 1), ba(s, "top.ba", 1, 1);
//   ab.connect(a.out, b.in); ba.connect(b.out, a.in); ab.preload(0);
//   s.traceVcd("ring.vcd", 0, 100); s.trace(a.count);  // optional waveform
//   s.run(1000);                                   // or s.runUntil([&]{ ... })
//   s.stats().writeJson("stats.json");             // top.a.busy, top.ab.words, kernel.cycles...
//
// The kernel is one class a header, as SystemC gives sc_module, sc_signal and sc_fifo theirs:
//   sim/module.h     Module, StallCause, Cycle, ModelError
//   sim/simulator.h  Simulator
//   sim/register.h   Register<T> (Signal<T>)
//   sim/channel.h    Channel<T>, Fifo<T>, In<T>, Out<T>
//   sim/queue.h      Queue<T>, a bounded queue inside one module
//   sim/kind.h       Kind<D>, Lane<T>: a module type's instances in one typed loop, their channels in arrays
//   sim/stats.h      Counter, Histogram, Stats
// This header includes the first four and sim/kind.h.
#pragma once

#include "sim/channel.h"
#include "sim/kind.h"
#include "sim/module.h"
#include "sim/register.h"
#include "sim/simulator.h"
