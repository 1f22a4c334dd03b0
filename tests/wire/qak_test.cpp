// the QAK line codec: the lines captured from the course's programs (docs/QAK-WIRE.md), the
// library's printed form, and every way a line can be wrong, with the reason it gives.
#include <catch2/catch.hpp>

#include "wire/qak.hpp"

using namespace cargotwin::wire;

namespace {

QakMsg ok(std::string_view line) {
  auto p = parse_line(line);
  if (auto* e = std::get_if<ParseError>(&p)) FAIL("'" << line << "' did not parse: " << e->reason << " (column " << e->column << ")");
  return std::get<QakMsg>(p);
}

ParseError bad(std::string_view line) {
  auto p = parse_line(line);
  if (std::holds_alternative<QakMsg>(p)) FAIL("'" << line << "' parsed, but it is not a valid line");
  return std::get<ParseError>(p);
}

}  // namespace

TEST_CASE("the lines captured from course clients and basicrobot24 parse and print in the library's form") {
  // (line as captured, the library's form)
  const std::vector<std::pair<std::string, std::string>> lines = {
      {"msg(doplan,request,gui23xyz9526,basicrobot,doplan( wwww, 330 ),1)", "msg(doplan,request,gui23xyz9526,basicrobot,doplan(wwww,330),1)"},
      {"msg(alarm,event,gui23xyz9526,none,alarm(frompython),2)", ""},
      {"msg(doplanfailed,reply,planexec,gui23xyz9526,doplanfailed(w),40)", ""},
      {"msg(engage,request,alien,basicrobot,engage(alien,330),1)", ""},
      {"msg(engagedone,reply,engager,alien,engagedone(alien),16)", ""},
      {"msg(moverobot,request,alien,basicrobot,moverobot(1,2),2)", ""},
      {"msg(moverobotdone,reply,robotpos,alien,moverobotdone(ok),27)", ""},
      {"msg(robotstate,reply,robotpos,alien,robotstate(pos(1,2),RIGHT),28)", ""},
      {"msg(createProduct,request,gui,productservice,product('{\"productId\":0,\"name\":\"p23\",\"weight\":230}'),3)", ""},
      {"msg(sonardata,event,sonar,none,distance(42),7)", ""},
      {"msg(led,dispatch,cargoservice,led,led(on),9)", ""},
  };
  for (const auto& [line, form] : lines) {
    const QakMsg m = ok(line);
    CHECK(print(m) == (form.empty() ? line : form));
    // what the printer writes parses back to the same message
    CHECK(ok(print(m)) == m);
  }
  const QakMsg d = ok(lines[0].first);
  CHECK(d.id == "doplan");
  CHECK(d.type == MsgType::request);
  CHECK(d.sender == "gui23xyz9526");
  CHECK(d.receiver == "basicrobot");
  CHECK(d.seq == 1);
  REQUIRE(d.content.is("doplan", 2));
  CHECK(d.content.args[0].kind == Term::Kind::atom);
  CHECK(d.content.args[0].text == "wwww");
  CHECK(d.content.args[1].integer == 330);

  const QakMsg e = ok(lines[1].first);
  CHECK(e.type == MsgType::event);
  CHECK(e.receiver == "none");

  const QakMsg rs = ok(lines[7].first);
  REQUIRE(rs.content.is("robotstate", 2));
  CHECK(rs.content.args[0].is("pos", 2));
  CHECK(rs.content.args[1].kind == Term::Kind::variable);  // RIGHT: a Prolog variable, as the real one sends it
  CHECK(rs.content.args[1].text == "RIGHT");

  const QakMsg cp = ok(lines[8].first);
  REQUIRE(cp.content.is("product", 1));
  CHECK(cp.content.args[0].kind == Term::Kind::quoted);
  CHECK(cp.content.args[0].text == "{\"productId\":0,\"name\":\"p23\",\"weight\":230}");
}

TEST_CASE("a reader accepts CR LF, blanks, lists, nested terms, quoted atoms with escapes, negative numbers") {
  CHECK(print(ok("msg(engage,request,alien,basicrobot,engage(alien,330),1)\r")) == "msg(engage,request,alien,basicrobot,engage(alien,330),1)");
  CHECK(print(ok("  msg( moverobot , request , a , basicrobot , moverobot( 4 , 3 ) , 5 )  ")) ==
        "msg(moverobot,request,a,basicrobot,moverobot(4,3),5)");
  CHECK(print(ok("msg(doplan,request,a,basicrobot,doplan([w, w,l ],330),1)")) == "msg(doplan,request,a,basicrobot,doplan([w,w,l],330),1)");
  CHECK(print(ok("msg(x,dispatch,a,b,f([]),1)")) == "msg(x,dispatch,a,b,f([]),1)");
  CHECK(print(ok("msg(setrobotstate,dispatch,a,basicrobot,setpos(-1,2,u),-3)")) == "msg(setrobotstate,dispatch,a,basicrobot,setpos(-1,2,u),-3)");
  CHECK(print(ok("msg(x,event,a,none,a(b(c(d([e,f(g)]))),h),1)")) == "msg(x,event,a,none,a(b(c(d([e,f(g)]))),h),1)");
  CHECK(print(ok("msg(x,event,a,none,t(1.5,-0.25),1)")) == "msg(x,event,a,none,t(1.5,-0.25),1)");
  CHECK(print(ok("msg(x,event,a,none,ok,1)")) == "msg(x,event,a,none,ok,1)");
  // a quote inside a quoted atom is \'; JSON's own escapes stay as written
  const QakMsg q = ok(R"(msg(createProduct,request,gui,productservice,product('{"name":"it\'s a \"box\"","weight":3}'),2))");
  REQUIRE(q.content.args.size() == 1);
  CHECK(q.content.args[0].text == R"({"name":"it's a \"box\"","weight":3})");
  CHECK(print(q) == R"(msg(createProduct,request,gui,productservice,product('{"name":"it\'s a \"box\"","weight":3}'),2))");
  const QakMsg bs = ok(R"(msg(x,event,a,none,t('a\\b','c\\','\\\'',x),1))");
  CHECK(bs.content.args[0].text == "a\\b");
  CHECK(bs.content.args[1].text == "c\\");
  CHECK(bs.content.args[2].text == "\\'");
  CHECK(print(bs) == R"(msg(x,event,a,none,t('a\b','c\\','\\\'',x),1))");
  CHECK(ok(print(bs)) == bs);
  // names with digits and underscores; camelCase ids of the productservice
  CHECK(ok("msg(getAllProductsAnswer,reply,exec_get1,cargo_service2,products('[]'),4)").sender == "exec_get1");
}

TEST_CASE("the term parser reads payloads: functor and typed arguments") {
  auto p = parse_term("moverobot(4,3)");
  REQUIRE(std::holds_alternative<Term>(p));
  const Term& t = std::get<Term>(p);
  CHECK(t.is("moverobot", 2));
  CHECK_FALSE(t.is("moverobot", 1));
  CHECK(t.args[0].is_int());
  CHECK(t.args[0].integer == 4);
  CHECK(t.args[1].integer == 3);
  auto atom = parse_term(" ok ");
  REQUIRE(std::holds_alternative<Term>(atom));
  CHECK(std::get<Term>(atom).is("ok"));
  CHECK(std::get<Term>(atom).is("ok", 0));
  CHECK(print(Term::compound("moverobotfailed", {Term::atom("ww"), Term::atom("wrw")})) == "moverobotfailed(ww,wrw)");
  CHECK(print(Term::compound("envmap", {Term::quoted("r1@11")})) == "envmap('r1@11')");
  CHECK(print(Term::number(-7)) == "-7");
  CHECK(std::holds_alternative<ParseError>(parse_term("moverobot(4,")));
  CHECK(std::holds_alternative<ParseError>(parse_term("")));
}

TEST_CASE("a bad line is an error value whose reason names what is wrong and what is allowed") {
  struct Case {
    std::string line;
    ParseErrorKind kind;
    std::string says;  // a part of the reason
    std::size_t column;  // 0: not checked
  };
  const std::vector<Case> cases = {
      {"", ParseErrorKind::empty, "empty", 1},
      {"   \r", ParseErrorKind::empty, "empty", 0},
      {"hello", ParseErrorKind::not_msg, "the atom hello", 1},
      {"msg(a,request,b,c,d)", ParseErrorKind::not_msg, "5 arguments", 1},
      {"msg(a,request,b,c,d,1,2)", ParseErrorKind::not_msg, "7 arguments", 1},
      {"message(a,request,b,c,d,1)", ParseErrorKind::not_msg, "message(...)", 1},
      {"msg(Engage,request,alien,basicrobot,engage(alien,330),1)", ParseErrorKind::bad_name, "MSGID is the variable Engage", 5},
      {"msg(engage,request,Alien,basicrobot,engage(alien,330),1)", ParseErrorKind::bad_name, "SENDER is the variable Alien", 20},
      {"msg(engage,request,alien,'basicrobot',engage(alien,330),1)", ParseErrorKind::bad_name, "RECEIVER is a quoted atom", 26},
      {"msg(engage,request,alien,42,engage(alien,330),1)", ParseErrorKind::bad_name, "lower-case atom", 26},
      {"msg(engage,Request,alien,basicrobot,engage(alien,330),1)", ParseErrorKind::bad_type, "dispatch, request, reply, event", 12},
      {"msg(engage,question,alien,basicrobot,engage(alien,330),1)", ParseErrorKind::bad_type, "the atom question", 12},
      {"msg(engage,request,alien,basicrobot,engage(alien,330),one)", ParseErrorKind::bad_seqnum, "must be an integer", 55},
      {"msg(engage,request,alien,basicrobot,engage(alien,330),1.5)", ParseErrorKind::bad_seqnum, "the number 1.5", 0},
      {"msg(engage,request,alien,basicrobot,engage(alien,330),1) x", ParseErrorKind::trailing, "after the end of the term", 58},
      {"msg(engage,request,alien,basicrobot,engage(alien,330),1).", ParseErrorKind::trailing, "'.'", 57},
      {"msg(engage,request,alien,basicrobot,engage(alien,330),1))", ParseErrorKind::trailing, "')'", 57},
      {"msg(engage,request,alien,basicrobot,engage(alien,330,1)", ParseErrorKind::syntax, "ends inside a term", 0},
      {"msg(engage,request,alien,basicrobot,Engage(alien),1)", ParseErrorKind::syntax, "lower-case letter", 37},
      {"msg (engage,request,alien,basicrobot,engage(alien),1)", ParseErrorKind::syntax, "a blank between 'msg' and '('", 5},
      {"msg(x,event,a,none,product('{\"a\":1}),1)", ParseErrorKind::syntax, "not closed", 28},
      {"msg(x,event,a,none,f(,),1)", ParseErrorKind::syntax, "unexpected ','", 22},
      {"msg(x,event,a,none,f(1a),1)", ParseErrorKind::syntax, "inside a number", 23},
      {"msg(x,event,a,none,f(-),1)", ParseErrorKind::syntax, "'-' must be followed by digits", 0},
      {"msg(x,event,a,none,f(99999999999999999999),1)", ParseErrorKind::syntax, "does not fit in 64 bits", 22},
      {"msg(x,event,a,none,f(\x01),1)", ParseErrorKind::syntax, "byte \\x01", 22},
      {"msg(x,event,a,none,f(a;b),1)", ParseErrorKind::syntax, "unexpected ';'", 0},
      {"msg(x,event,a,none,f(a)\n,1)", ParseErrorKind::syntax, "byte \\x0a", 0},
  };
  for (const auto& c : cases) {
    INFO(c.line);
    const ParseError e = bad(c.line);
    CHECK(to_string(e.kind) == to_string(c.kind));
    CHECK_THAT(e.reason, Catch::Contains(c.says));
    if (c.column) CHECK(e.column == c.column);
  }
}

TEST_CASE("nesting is bounded: a hostile line cannot exhaust the stack") {
  std::string deep = "msg(x,event,a,none,";
  for (int i = 0; i < 100000; ++i) deep += "f(";
  const ParseError e = bad(deep);
  CHECK(e.kind == ParseErrorKind::too_deep);
  CHECK_THAT(e.reason, Catch::Contains("deeper than 64"));
  std::string lists = "msg(x,event,a,none,";
  for (int i = 0; i < 100000; ++i) lists += "[";
  CHECK(bad(lists).kind == ParseErrorKind::too_deep);
  // just inside the limit is fine
  std::string fine = "f(";
  for (int i = 0; i < max_depth - 1; ++i) fine += "f(";
  fine += "x";
  for (int i = 0; i < max_depth; ++i) fine += ")";
  CHECK(std::holds_alternative<Term>(parse_term(fine)));
}
