// basicrobot24's context logic with the timed fake motion: every reply exactly as the running
// basicrobot24 writes it (answering actor, name, payload), the owner rules, alarm after the
// current move, and the behaviours copied (obstacle target) or deliberately not (setdirection).
#include <catch2/catch.hpp>

#include "tests/wire/fake_motion.hpp"
#include "wire/basicrobot24.hpp"

using namespace cargotwin;
using namespace cargotwin::wire;
using wire::testing::FakeMotion;
using wire::testing::make_map;

namespace {

QakMsg line(const std::string& text) {
  auto p = parse_line(text);
  REQUIRE(std::holds_alternative<QakMsg>(p));
  return std::get<QakMsg>(p);
}

// the state machine and its fake robot on a 6 x 5 map with an obstacle at (3,1); time in s
struct Rig {
  FakeMotion motion{make_map(6, 5, {{3, 1}})};
  BasicRobot24 br{motion};
  double t = 0;
  std::vector<Reply> replies;
  std::vector<Note> notes;

  // send a line on connection `conn`; the replies it produced at once, printed
  std::vector<std::string> send(const std::string& text, std::uint64_t conn = 1) {
    Output out;
    br.handle(line(text), conn, out);
    return take(out);
  }
  // run the fake robot until time `until`; the replies produced meanwhile, printed
  std::vector<std::string> run(double until, double dt = 0.01) {
    std::vector<std::string> got;
    while (t < until - 1e-9) {
      t += dt;
      if (auto end = motion.advance(t)) {
        Output out;
        br.motion_ended(*end, out);
        for (auto& s : take(out)) got.push_back(s);
      }
    }
    return got;
  }
  std::vector<std::string> take(Output& out) {
    std::vector<std::string> s;
    for (auto& r : out.replies) {
      s.push_back(print(r.msg));
      CHECK(line(s.back()) == r.msg);  // what it writes reads back as the same message (RIGHT a variable)
      replies.push_back(r);
    }
    for (auto& n : out.notes) notes.push_back(n);
    return s;
  }
};

using V = std::vector<std::string>;

}  // namespace

TEST_CASE("the captured conversation: engage, moverobot(1,2), moverobotdone(ok) and robotstate facing RIGHT") {
  Rig r;
  CHECK(r.send("msg(engage,request,alien,basicrobot,engage(alien,330),1)") == V{"msg(engagedone,reply,engager,alien,engagedone(alien),1)"});
  CHECK(r.br.owner() == "alien");
  CHECK(r.br.step_ms() == 330);
  CHECK(r.send("msg(moverobot,request,alien,basicrobot,moverobot(1,2),2)").empty());
  CHECK(r.br.busy());
  // the plan from (0,0) facing DOWN: two cells down, a left turn (to RIGHT), a cell: 3 x 0.33 + 0.3 s
  CHECK(r.run(1.2).empty());
  CHECK(r.run(1.4) == V{"msg(moverobotdone,reply,robotpos,alien,moverobotdone(ok),2)",
                        "msg(robotstate,reply,robotpos,alien,robotstate(pos(1,2),RIGHT),3)"});
  CHECK_FALSE(r.br.busy());
  // the replies go back on the connection that carried the request
  for (const auto& rep : r.replies) CHECK(rep.conn == 1);
  CHECK(r.send("msg(getrobotstate,request,anyone,basicrobot,getrobotstate(x),3)", 7) ==
        V{"msg(robotstate,reply,robotpos,anyone,robotstate(pos(1,2),RIGHT),4)"});
  CHECK(r.replies.back().conn == 7);
}

TEST_CASE("owner rules: the SENDER of engage owns the robot, others are refused, the console passes every check") {
  Rig r;
  // before any engage nobody but the console may move it
  CHECK(r.send("msg(moverobot,request,bob,basicrobot,moverobot(1,0),1)") == V{"msg(moverobotfailed,reply,robotpos,bob,moverobotfailed(none,youarenotowner),1)"});
  CHECK(r.send("msg(doplan,request,bob,basicrobot,doplan(w,330),1)") == V{"msg(doplanfailed,reply,planexec,bob,doplanfailed(youarenotowner),2)"});
  CHECK(r.send("msg(step,request,bob,basicrobot,step(330),1)") == V{"msg(stepfailed,reply,basicrobot,bob,stepfailed(0,youarenotowner),3)"});
  // the OWNER argument is ignored: alice owns it, whatever she wrote
  CHECK(r.send("msg(engage,request,alice,basicrobot,engage(someoneelse,400),1)") == V{"msg(engagedone,reply,engager,alice,engagedone(alice),4)"});
  CHECK(r.br.step_ms() == 400);
  CHECK(r.send("msg(engage,request,bob,basicrobot,engage(bob,330),1)") == V{"msg(engagerefused,reply,engager,bob,engagerefused(alice),5)"});
  CHECK(r.send("msg(engage,request,alice,basicrobot,engage(alice,330),2)") == V{"msg(engagedone,reply,engager,alice,engagedone(alice),6)"});
  CHECK(r.send("msg(moverobot,request,bob,basicrobot,moverobot(1,0),2)") == V{"msg(moverobotfailed,reply,robotpos,bob,moverobotfailed(none,youarenotowner),7)"});
  // non-owner dispatches are ignored (and noted)
  CHECK(r.send("msg(cmd,dispatch,bob,basicrobot,cmd(w),3)").empty());
  CHECK(r.motion.commands().empty());
  REQUIRE_FALSE(r.notes.empty());
  CHECK(r.notes.back().kind == NoteKind::not_owner);
  CHECK(r.send("msg(setrobotstate,dispatch,bob,basicrobot,setpos(4,4,u),3)").empty());
  CHECK(r.motion.pose().cell == GridCell{0, 0});
  // the console moves it without engaging, and the owner stays alice
  CHECK(r.send("msg(step,request,gui23xyz9526,basicrobot,step(200),1)").empty());
  CHECK(r.run(0.3) == V{"msg(stepdone,reply,basicrobot,gui23xyz9526,stepdone(200),8)"});
  CHECK(r.br.owner() == "alice");
  CHECK(r.send("msg(engage,request,gui23xyz9526,basicrobot,engage(gui23xyz9526,330),1)") ==
        V{"msg(engagedone,reply,engager,gui23xyz9526,engagedone(alice),9)"});
  CHECK(r.br.owner() == "alice");
  // disengage is not checked: after it bob may engage
  CHECK(r.send("msg(disengage,dispatch,bob,basicrobot,disengage(bob),4)").empty());
  CHECK(r.br.owner().empty());
  CHECK(r.send("msg(engage,request,bob,basicrobot,engage(bob,330),5)") == V{"msg(engagedone,reply,engager,bob,engagedone(bob),10)"});
  CHECK(r.send("msg(cmd,dispatch,bob,basicrobot,cmd(l),6)").empty());
  CHECK(r.motion.commands() == std::vector<char>{'l'});
}

TEST_CASE("alarm: a running moverobot stops after its current move and fails with PLANDONE and PLANTODO") {
  Rig r;
  r.send("msg(engage,request,alien,basicrobot,engage(alien,330),1)");
  // (0,0) DOWN to (4,3): three cells down, a left turn to RIGHT, four cells: wwwlwwww
  CHECK(r.send("msg(moverobot,request,alien,basicrobot,moverobot(4,3),2)").empty());
  CHECK(r.run(0.5).empty());  // inside the second cell's move (0.33 .. 0.66 s)
  CHECK(r.send("msg(alarm,event,gui23xyz9526,none,alarm(frompython),2)").empty());
  CHECK(r.run(0.65).empty());  // the current move goes on to its end
  CHECK(r.run(0.7) == V{"msg(moverobotfailed,reply,robotpos,alien,moverobotfailed(ww,wlwwww),2)"});
  CHECK(r.send("msg(getrobotstate,request,alien,basicrobot,getrobotstate(x),3)") == V{"msg(robotstate,reply,robotpos,alien,robotstate(pos(0,2),DOWN),3)"});
  // alarm with nothing running changes nothing, and the next moverobot runs to its end
  CHECK(r.send("msg(alarm,event,gui23xyz9526,none,alarm(x),4)").empty());
  CHECK(r.send("msg(moverobot,request,alien,basicrobot,moverobot(0,4),5)").empty());
  CHECK(r.run(1.5) == V{"msg(moverobotdone,reply,robotpos,alien,moverobotdone(ok),4)",
                        "msg(robotstate,reply,robotpos,alien,robotstate(pos(0,4),DOWN),5)"});
}

TEST_CASE("alarm during a plan's last move: the plan is done anyway (as planexec's nonextmovesincealarm)") {
  Rig r;
  r.send("msg(engage,request,alien,basicrobot,engage(alien,300),1)");
  r.send("msg(moverobot,request,alien,basicrobot,moverobot(0,1),2)");
  r.run(0.1);
  r.send("msg(alarm,event,gui23xyz9526,none,alarm(x),3)");
  CHECK(r.run(0.5) == V{"msg(moverobotdone,reply,robotpos,alien,moverobotdone(ok),2)",
                        "msg(robotstate,reply,robotpos,alien,robotstate(pos(0,1),DOWN),3)"});
}

TEST_CASE("moverobot to an obstacle cell or to where the robot is: moverobotdone(ok) at once, no move") {
  Rig r;
  r.send("msg(engage,request,alien,basicrobot,engage(alien,330),1)");
  CHECK(r.send("msg(moverobot,request,alien,basicrobot,moverobot(3,1),2)") ==
        V{"msg(moverobotdone,reply,robotpos,alien,moverobotdone(ok),2)", "msg(robotstate,reply,robotpos,alien,robotstate(pos(0,0),DOWN),3)"});
  CHECK(r.send("msg(moverobot,request,alien,basicrobot,moverobot(0,0),3)") ==
        V{"msg(moverobotdone,reply,robotpos,alien,moverobotdone(ok),4)", "msg(robotstate,reply,robotpos,alien,robotstate(pos(0,0),DOWN),5)"});
  CHECK(r.motion.started() == 0);
  // outside the map, and a payload that is not two integers: the failure reply, and a note saying why
  CHECK(r.send("msg(moverobot,request,alien,basicrobot,moverobot(9,0),4)") == V{"msg(moverobotfailed,reply,robotpos,alien,moverobotfailed(n,badrequest),6)"});
  CHECK_THAT(r.notes.back().text, Catch::Contains("outside the map (6 columns x 5 rows"));
  CHECK(r.send("msg(moverobot,request,alien,basicrobot,moverobot(a,b),5)") == V{"msg(moverobotfailed,reply,robotpos,alien,moverobotfailed(n,badrequest),7)"});
  CHECK(r.notes.back().kind == NoteKind::bad_payload);
  CHECK_THAT(r.notes.back().text, Catch::Contains("moverobot(X,Y) with integer"));
  CHECK(r.motion.started() == 0);
}

TEST_CASE("an obstacle appearing on the way: moverobotfailed with the moves done and the moves left") {
  Rig r;
  r.send("msg(engage,request,alien,basicrobot,engage(alien,330),1)");
  r.motion.block({0, 2});  // after the plan was made: the robot finds it when it gets there
  r.send("msg(moverobot,request,alien,basicrobot,moverobot(0,4),2)");
  CHECK(r.run(1.0) == V{"msg(moverobotfailed,reply,robotpos,alien,moverobotfailed(w,www),2)"});
}

TEST_CASE("doplan: doplandone echoes the plan (lists joined), doplanfailed gives the moves not done") {
  Rig r;
  r.send("msg(engage,request,alien,basicrobot,engage(alien,330),1)");
  CHECK(r.send("msg(doplan,request,alien,basicrobot,doplan([w, w,l],250),2)").empty());
  CHECK(r.run(1.0) == V{"msg(doplandone,reply,planexec,alien,doplandone(wwl),2)"});
  CHECK(r.motion.pose().cell == GridCell{0, 2});
  CHECK(r.motion.pose().dir == Dir::right);
  // as the course notebook: doplan( wwww, 330 ), then alarm(frompython) during the first move
  CHECK(r.send("msg(doplan,request,gui23xyz9526,basicrobot,doplan( wwww, 330 ),1)").empty());
  r.run(1.1);
  r.send("msg(alarm,event,gui23xyz9526,none,alarm(frompython),2)");
  CHECK(r.run(2.0) == V{"msg(doplanfailed,reply,planexec,gui23xyz9526,doplanfailed(www),3)"});
  // into the obstacle at (3,1): the move that failed is still to do
  r.send("msg(setrobotstate,dispatch,alien,basicrobot,setpos(1,1,r),3)");
  CHECK(r.send("msg(doplan,request,alien,basicrobot,doplan(www,330),4)").empty());
  CHECK(r.run(3.0) == V{"msg(doplanfailed,reply,planexec,alien,doplanfailed(ww),4)"});
  CHECK(r.send("msg(doplan,request,alien,basicrobot,doplan(wxw,330),5)") == V{"msg(doplanfailed,reply,planexec,alien,doplanfailed(badrequest),5)"});
}

TEST_CASE("step: stepdone(TIME), stepfailed(DURATION,obst) at a wall") {
  Rig r;
  r.send("msg(engage,request,alien,basicrobot,engage(alien,330),1)");
  CHECK(r.send("msg(step,request,alien,basicrobot,step(350),2)").empty());
  CHECK(r.run(0.3).empty());
  CHECK(r.run(0.4) == V{"msg(stepdone,reply,basicrobot,alien,stepdone(350),2)"});
  CHECK(r.motion.pose().cell == GridCell{0, 1});
  // facing the map's top edge
  r.send("msg(setrobotstate,dispatch,alien,basicrobot,setpos(2,0,u),3)");
  r.send("msg(step,request,alien,basicrobot,step(400),4)");
  CHECK(r.run(0.5) == V{"msg(stepfailed,reply,basicrobot,alien,stepfailed(200,obst),3)"});
  CHECK(r.send("msg(step,request,alien,basicrobot,step(fast),5)") == V{"msg(stepfailed,reply,basicrobot,alien,stepfailed(0,badrequest),4)"});
}

TEST_CASE("getrobotstate and getenvmap answer anyone, setrobotstate and setdirection") {
  Rig r;
  CHECK(r.send("msg(getrobotstate,request,x,basicrobot,getrobotstate(0),1)") == V{"msg(robotstate,reply,robotpos,x,robotstate(pos(0,0),DOWN),1)"});
  CHECK(r.send("msg(getenvmap,request,x,basicrobot,getenvmap(0),1)") == V{"msg(envmap,reply,robotpos,x,envmap('r11111@111X11@111111@111111@111111'),2)"});
  r.send("msg(engage,request,alien,basicrobot,engage(alien,330),1)");
  r.send("msg(setrobotstate,dispatch,alien,basicrobot,setpos(2,3,l),2)");
  CHECK(r.send("msg(getrobotstate,request,x,basicrobot,getrobotstate(0),1)") == V{"msg(robotstate,reply,robotpos,x,robotstate(pos(2,3),LEFT),4)"});
  // anything but u d l r means down
  r.send("msg(setrobotstate,dispatch,alien,basicrobot,setpos(2,3,q),3)");
  CHECK(r.motion.pose().dir == Dir::down);
  // setdirection to the direction it already faces: a no-op (the running one dies on it)
  r.send("msg(setdirection,dispatch,alien,basicrobot,dir(down),4)");
  CHECK_FALSE(r.br.busy());
  CHECK(r.motion.started() == 0);
  r.send("msg(setdirection,dispatch,alien,basicrobot,dir(up),5)");
  CHECK(r.br.busy());
  // robotpos is busy turning: getrobotstate waits for the turn to end
  CHECK(r.send("msg(getrobotstate,request,x,basicrobot,getrobotstate(0),6)").empty());
  CHECK(r.run(1.0) == V{"msg(robotstate,reply,robotpos,x,robotstate(pos(2,3),UP),5)"});
  r.send("msg(setdirection,dispatch,alien,basicrobot,dir(sideways),7)");
  CHECK(r.notes.back().kind == NoteKind::bad_payload);
  CHECK_THAT(r.notes.back().text, Catch::Contains("up down left right"));
}

TEST_CASE("one motion at a time: requests that come while one runs wait their turn, in order") {
  Rig r;
  r.send("msg(engage,request,alien,basicrobot,engage(alien,330),1)");
  r.send("msg(moverobot,request,alien,basicrobot,moverobot(0,2),2)", 1);
  CHECK(r.send("msg(getrobotstate,request,alien,basicrobot,getrobotstate(0),3)", 1).empty());
  CHECK(r.send("msg(moverobot,request,alien,basicrobot,moverobot(0,3),4)", 2).empty());
  CHECK(r.br.waiting() == 2);
  // engage is the engager's: answered at once
  CHECK(r.send("msg(engage,request,bob,basicrobot,engage(bob,330),5)", 3) == V{"msg(engagerefused,reply,engager,bob,engagerefused(alien),2)"});
  const V got = r.run(2.0);
  CHECK(got == V{"msg(moverobotdone,reply,robotpos,alien,moverobotdone(ok),3)", "msg(robotstate,reply,robotpos,alien,robotstate(pos(0,2),DOWN),4)",
                 "msg(robotstate,reply,robotpos,alien,robotstate(pos(0,2),DOWN),5)", "msg(moverobotdone,reply,robotpos,alien,moverobotdone(ok),6)",
                 "msg(robotstate,reply,robotpos,alien,robotstate(pos(0,3),DOWN),7)"});
  CHECK(r.replies.back().conn == 2);
}

TEST_CASE("messages basicrobot24 does not handle, or in the wrong type, are dropped with a note") {
  Rig r;
  CHECK(r.send("msg(fly,request,x,basicrobot,fly(1),1)").empty());
  CHECK(r.notes.back().kind == NoteKind::unhandled);
  CHECK_THAT(r.notes.back().text, Catch::Contains("fly is not a message of basicrobot24"));
  CHECK(r.send("msg(moverobot,dispatch,x,basicrobot,moverobot(1,1),1)").empty());
  CHECK(r.notes.back().kind == NoteKind::wrong_type);
  CHECK_THAT(r.notes.back().text, Catch::Contains("takes it as a request"));
  CHECK(r.send("msg(getrobotstate,request,x,cargoservice,getrobotstate(0),1)").empty());
  CHECK(r.notes.back().kind == NoteKind::unhandled);
  CHECK(r.send("msg(sonardata,event,sonar,none,distance(30),1)").empty());
  CHECK(r.replies.empty());
}
